# @package _global_
# UC-SAC with the footprint risk (docs/decisions.md "A risk of what the command does"): the model of the
# thesis's "user-compliant SAC" rows in wcrl's tables. One choice of the group assist_variant, so that one
# multirun trains a table's models (docs/results/chapter4.md):
#   python -m wcrl.train -m +experiment=assist user=laggy +assist_variant=footprint,norisk seed=0,1,2   # Fig. 4.7
task:
  risk:
    mode: footprint
