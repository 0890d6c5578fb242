# Eye-in-hand pinhole camera (MuJoCo fovy is vertical: f = (height/2) / tan(fovy/2) pixels).
fovy_deg: 60.0
width: 640
height: 480
offset: [0.0, 0.0, 0.06]   # m, camera position in the flange frame (optical axis = flange z)
