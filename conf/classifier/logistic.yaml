# Multinomial logistic regression; C is the inverse L2 regularisation strength.
name: logistic
C: 1.0
max_iter: 1000
