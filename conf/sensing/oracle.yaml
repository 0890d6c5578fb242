# The controller reads the obstacles' exact pose every control step (the paper's assumption of a depth
# sensor that measures every distance); their velocity by finite difference. Typed by
# vsrun.sensing.params.SensingParams.
kind: oracle
