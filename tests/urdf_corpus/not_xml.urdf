This is not a URDF.
link1 mass = 1 kg; joint1 revolute about z.
