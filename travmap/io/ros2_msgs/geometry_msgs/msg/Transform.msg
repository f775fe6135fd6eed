# This represents the transform between two coordinate frames in free space.

Vector3 translation
Quaternion rotation
