t = [0 0.004 0.008];
x_angle_meas = [0 1 2];
y_angle_meas = [0 0 Inf];
IMU_Gyr1 = [1 2 3; 4 5 6; 7 8 9];
