# A preset of the zigzag policy: longer legs that grow faster. `policy=zigzag_wide`; it extends
# the schema option `zigzag` (the ZigzagConfig dataclass), so every key is still typed.
defaults:
  - zigzag
  - _self_

leg_steps: 12
leg_growth: 1.5
