# Eq. (24) as published. Every controller key and its default is a field of
# vsrun/control/params.py:ControllerParams (nu1 from the case studies: rho1 = 0.3, rho2 = 0.05, alpha = 7;
# nu2 is not given in the paper: it relaxes slightly earlier than the repulsion acts); the other
# controllers start from this file and pick their own values.
kind: paper
