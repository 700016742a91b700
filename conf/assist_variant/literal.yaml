# @package _global_
# UC-SAC with the literal Eq. 4.10-4.11 risk (the config default, named for sweeps; shown to fail on the
# track: docs/decisions.md "A risk of what the command does").
task:
  risk:
    mode: literal
