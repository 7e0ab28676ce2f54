# Multinomial logistic regression; C is the inverse L2 regularisation strength.
# The parameters not set here keep their declared defaults (sensorbot-list classifier); classifier.<key>=... sets any.
defaults:
  - /declared/classifier/logistic@_here_
  - _self_

name: logistic
