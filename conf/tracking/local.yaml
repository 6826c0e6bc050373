# MLflow. uri: null = the embedded store, a SQLite file at <project>/.robo/mlflow.db with
# artifacts in <project>/.robo/mlartifacts (git-ignored; `robo tracking-ui` or
# `mlflow ui --backend-store-uri sqlite:///$PWD/.robo/mlflow.db` shows it).
enabled: true
uri: null
experiment: robo
