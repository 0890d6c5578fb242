# tc with beta = arg(c21) - alpha, the direction of the third-order moment c21 from the principal axis: a
# redundant moment-only set that tells apart the tilts where tc stops with zero error (docs/poses.md).
name: tc_plus
