% rate_hz: 250
t = [0.004; 0.008 ...
 ; 0.012];
x_angle_meas = [359.5, 0.3, 0.7];
y_angle_meas(3) = 45; IMU_Gyr1(3,:) = [1 -2 +3];
IMU_Acc1 = [1 2 3; 4,5,6
  7 8 NaN]';
%{
block
%}
IMU_Comp = NaN(3,3);
gimbal_log_text_ = {
'1 2 '
'3 4 '
'5 6 '
};
gimbal_log_data_ = reshape(sscanf([gimbal_log_text_{:}], '%f'), 2, []).';
IMU_data_index = gimbal_log_data_(:,1);
clear gimbal_log_text_ gimbal_log_data_;
