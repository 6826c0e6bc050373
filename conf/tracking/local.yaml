# The embedded store: a SQLite file at <project>/.robo/mlflow.db, artifacts in .robo/mlartifacts
# (git-ignored); `mlflow ui --backend-store-uri sqlite:///$PWD/.robo/mlflow.db` shows it.
enabled: true
uri: null
experiment: robo
required: true
