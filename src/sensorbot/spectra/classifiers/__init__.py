"""Classifiers (registered ``classifier`` components): LDA, SVM, torch MLP, kNN, logistic, PLS-DA.

Seed §2.2.3 and §3.5.4.1. Every classifier is a scikit-learn estimator with typed parameters:
``fit(X, y)``, ``predict``, ``predict_proba`` and ``classes_``; all are serialisable with skops.
"""
