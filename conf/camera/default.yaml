# Eye-in-hand pinhole camera (MuJoCo fovy is vertical: f = (height/2) / tan(fovy/2) pixels). Every key, its
# type and its default: vsrun/episode/spec.py:CameraParams (the mount and intrinsics of
# vsrun/sim/scene.py:CameraMount, 640 x 480 px at 60 deg; the feature source of SensorSpec and CameraTiming).
offset: [0.0, 0.0, 0.06]   # m, camera position in the flange frame (optical axis = flange z)
