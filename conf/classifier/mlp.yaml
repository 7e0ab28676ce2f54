# The seed's network (§4.4.5): one hidden layer of 10 tanh units, one logistic-sigmoid output per class,
# full-batch backpropagation (here with Adam). Inputs standardised on the training spectra.
# The parameters not set here keep their declared defaults (sensorbot-list classifier); classifier.<key>=... sets any.
defaults:
  - /declared/classifier/mlp@_here_
  - _self_

name: mlp
weight_decay: 0.01    # mild L2 (the seed gives none): small training sets generalise better across instruments
