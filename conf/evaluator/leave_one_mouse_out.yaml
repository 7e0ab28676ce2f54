# Mouse colon data: grouped cross-validation, one mouse held out per fold (no mouse in train and test).
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/leave_one_group_out@_here_
  - _self_

name: leave_one_group_out
key: mouse
