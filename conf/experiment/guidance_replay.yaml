# @package _global_
# Replay a recorded scan session (the session/ folder of a guidance_phantom or guidance_session run)
# through the same tracking/classification/marker pipeline and check it reproduces the recording.
#   sensorbot experiment=guidance_replay task.session=runs/hydra/<date>/<time>/session
#   sensorbot experiment=guidance_replay task.session=null task.run_id=<MLflow run id>
task:
  name: guidance_replay
  session: ???        # a session folder; or set null and give run_id
  run_id: null        # an MLflow run whose artifacts hold session/
  igtl_port: null     # stream the replay to OpenIGTLink on this port (null: no streaming)
  realtime: false     # pace the replay at the recorded speed
