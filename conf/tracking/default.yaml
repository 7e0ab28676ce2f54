# Embedded MLflow store: SQLite at <root>/mlflow.db, artifacts in <root>/artifacts (root relative to the
# folder you launch from). Set `uri` to use another store, e.g. http://127.0.0.1:5000 or
# postgresql://user@host/db; `experiment` names the MLflow experiment (default: the task name).
root: runs
uri: null
artifact_root: null
experiment: null
