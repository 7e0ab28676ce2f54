# @package _global_
# Groups from the subfolders of a files dataset (here the ramanchada2 instrument folders), combined with set
# operations; each result is previewed (previews.json) and, with commit, saved with the groups to groups.yaml.
#   sensorbot experiment=groups_setops task.save_to=runs/groups.yaml    # then dataset=group_file uses it
defaults:
  - /dataset: text_folder
  - /declared/experiment/groups_setops@task
  - _self_

task:
  name: groups_setops
  operations:
    - {op: union, a: FNMT-B_BW785, b: FNMT-B_BW785/twinning, name: FNMT-B_785_all, notes: "all FNMT-B 785 nm files"}
    - {op: union, a: ICV_BW785, b: ICV_BW785/twinning, name: ICV_785_all}
    - {op: union, a: FNMT-B_785_all, b: ICV_785_all, name: BW785_all}
    - {op: difference, a: BW785_all, b: ICV_BW785/twinning, name: BW785_without_ICV_twinning}
    - {op: intersection, a: BW785_all, b: FMNT-M_BW532, name: empty_on_purpose}
