# Leave-one-out (seed §3.5.4): every spectrum classified by the pipeline refit on all the others.
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/leave_one_out@_here_
  - _self_

name: leave_one_out
