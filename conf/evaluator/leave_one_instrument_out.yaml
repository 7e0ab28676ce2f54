# ramanchada2 data: one instrument (provider_device+laser folder) held out per fold.
name: leave_one_group_out
key: instrument
missing_class: error
