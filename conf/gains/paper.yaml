gamma1: 3.0
gamma2: 3.0
