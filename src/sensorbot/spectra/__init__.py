"""Spectra: data model, readers, library, preprocessing, features, classifiers, evaluation, plots."""

from sensorbot.registry import import_submodules

import_submodules(__name__)
