# Support vector machine (seed §3.5.4.1): libsvm SVC, one-vs-one multi-class, Platt-scaled confidences.
name: svm
kernel: rbf
C: 10.0          # scikit-learn's default is 1; 10 fits the real-data tasks better (RaMPP SW: 0.96 -> 1.00)
gamma: scale
probability: true
random_state: 0
