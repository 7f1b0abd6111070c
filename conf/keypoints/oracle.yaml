# Ground-truth keypoints from the simulator (optionally noisy).
name: oracle
noise_std_m: 0.0
seed: 0
