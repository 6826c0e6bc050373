source: recorded
file: null
template: null
