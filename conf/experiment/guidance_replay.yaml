# @package _global_
# Replay a recorded scan session (the session/ folder of a guidance_phantom or guidance_session run)
# through the same tracking/classification/marker pipeline and check it reproduces the recording.
#   sensorbot experiment=guidance_replay task.session=runs/hydra/<date>/<time>/session
#   sensorbot experiment=guidance_replay task.session=null task.run_id=<MLflow run id>   (read from tracking.uri's store)
# Watch it in the browser (http://127.0.0.1:8050/) at the recorded pace, or step by step from the page:
#   sensorbot experiment=guidance_replay task.session=<folder> task.live_view.port=8050 task.speed=1
#   sensorbot experiment=guidance_replay task.session=<folder> task.live_view.port=8050 task.step=true
defaults:
  - /declared/experiment/guidance_replay@task
  - _self_

task:
  name: guidance_replay
  live_view:          # the browser view (sensorbot.guidance.live_view)
    port: null        # null = off, 0 = any free port
    host: 127.0.0.1   # bind address (127.0.0.1: this machine only)
    max_rate_hz: 30   # at most this many updates a second per page (newer states replace older ones)
    wait_for_page_s: 0  # hold the session up to this long (s) for a page to open; 0 = start at once
