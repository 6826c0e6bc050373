enabled: false
uri: null
experiment: robo
