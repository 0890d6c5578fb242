# Fuzzy planner disabled: the desired kept features are held (hold planner), as in the paper's
# alternative "set as these values at the last capture of the visual servoing task" (section III.D).
enabled: false
