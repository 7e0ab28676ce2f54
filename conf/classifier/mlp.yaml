# The seed's network (§4.4.5): one hidden layer of 10 tanh units, one logistic-sigmoid output per class,
# full-batch backpropagation (here with Adam). Inputs standardised on the training spectra.
name: mlp
hidden_sizes: [10]
activation: tanh      # tanh | relu | logistic
output: sigmoid       # sigmoid (one logistic unit per class) | softmax
optimizer: adam       # adam | sgd (with momentum)
epochs: 500
learning_rate: 0.01
weight_decay: 0.01    # mild L2 (the seed gives none): small training sets generalise better across instruments
momentum: 0.9
standardize: true
seed: 0
