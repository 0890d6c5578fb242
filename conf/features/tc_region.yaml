# tc of the dense region the target's corners bound (exact polygon moments, a = m00), not of the four corners
# as points: the region's moments (docs/poses.md).
name: tc_region
