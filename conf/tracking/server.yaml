# A shared MLflow tracking server: set tracking.uri=http://host:5000 on the command line or here.
enabled: true
uri: http://127.0.0.1:5000
experiment: robo
required: true
