# Tahri & Chaumette 2005 (ViSP's vpFeatureMomentCommon): (x_n, y_n, a_n, P_x, P_y, alpha) for non-symmetric
# objects (target=quad), alpha over (-pi, pi] from the third-order moments. docs/derivations.md, docs/poses.md.
name: tc
