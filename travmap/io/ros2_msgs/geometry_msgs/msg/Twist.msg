# This expresses velocity in free space broken into its linear and angular parts.

Vector3  linear
Vector3  angular
