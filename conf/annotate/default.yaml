source: template
file: null
templates: ${env.instructions}   # the task's phrasings (eval also uses its held-out ones)
