# Support vector machine (seed §3.5.4.1): libsvm SVC, one-vs-one multi-class, Platt-scaled confidences.
name: svm
kernel: rbf
C: 1.0
gamma: scale
probability: true
random_state: 0
