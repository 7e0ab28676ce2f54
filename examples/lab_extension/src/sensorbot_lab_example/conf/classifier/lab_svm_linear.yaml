# The lab's preferred classifier: a linear SVM with a small C.
name: svm
kernel: linear
C: 0.5
probability: true
random_state: 0
