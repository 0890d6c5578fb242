# Visual servoing from q_init to q_des with no obstacle, for 10 s (the defaults of
# vsrun/episode/spec.py:ScenarioParams).
name: free
