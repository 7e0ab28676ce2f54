# Support vector machine (seed §3.5.4.1): libsvm SVC, one-vs-one multi-class, Platt-scaled confidences.
# The parameters not set here keep their declared defaults (sensorbot-list classifier); classifier.<key>=... sets any.
defaults:
  - /declared/classifier/svm@_here_
  - _self_

name: svm
C: 10.0          # scikit-learn's default is 1; 10 fits the real-data tasks better (RaMPP SW: 0.96 -> 1.00)
