enabled: false
uri: null
experiment: robo
required: true
