# ramanchada2 data: one instrument (provider_device+laser folder) held out per fold.
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/leave_one_group_out@_here_
  - _self_

name: leave_one_group_out
key: instrument
