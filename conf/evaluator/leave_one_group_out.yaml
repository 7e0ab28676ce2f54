# Hold out all spectra of one value of a metadata field per fold (patient, mouse, instrument, lot).
# The parameters not set here keep their declared defaults (sensorbot-list evaluator); evaluator.<key>=... sets any.
defaults:
  - /declared/evaluator/leave_one_group_out@_here_
  - _self_

name: leave_one_group_out
key: group
