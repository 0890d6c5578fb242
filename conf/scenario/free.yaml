# Visual servoing from q_init to q_des with no obstacle.
name: free
duration_s: 10.0
obstacles: []
