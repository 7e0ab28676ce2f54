# Mouse colon data: grouped cross-validation, one mouse held out per fold (no mouse in train and test).
name: leave_one_group_out
key: mouse
missing_class: error
