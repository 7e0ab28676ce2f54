# Hold out all spectra of one value of a metadata field per fold (patient, mouse, instrument, lot).
name: leave_one_group_out
key: group
missing_class: error
