# @package _global_
# ramanchada2 reference materials: polystyrene / calcite / silicon, leave one instrument out, on the common
# range 150-1990 cm^-1 (the dataset resamples). Raw counts with very different fluorescence backgrounds:
# spike removal, imodpoly background and SNV (the seed chain's min-max scaling lets the weak, noisy silicon
# spectra of FMNT-M_Ho785 look like polystyrene: 0.91 with LDA, 0.99 with SVM).
#   sensorbot -m experiment=raman_evaluate_ramanchada2 classifier=lda,svm,mlp
defaults:
  - raman_evaluate
  - override /dataset: ramanchada2
  - override /preprocess: despike_snv
  - override /evaluator: leave_one_instrument_out
  - _self_

dataset:
  materials: [polystyrene, calcite, silicon]
