# The avoidability reference of the safety campaign: no visual task, the arm only moves away from the
# obstacles as fast as its joint speed and position limits allow (vsrun/control/controllers/evade.py).
# nu1/nu2 are kept for the log (and rho2 of nu1 is the safety distance the metrics check).
defaults:
  - paper
  - _self_

kind: evade
