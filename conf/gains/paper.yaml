# gamma1 = gamma2 = 3 of the case studies (eq. 25): the defaults of vsrun/control/params.py:Gains.
