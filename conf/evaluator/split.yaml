# One fold by metadata: train on spectra whose `key` is in `train`, test on those in `test`.
name: split
key: water
train: [FW, ref]
test: [SW]
missing_class: error
