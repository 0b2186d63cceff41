variant: dlow
data: data/default
out: runs/final2/dlow
init_from: null
epochs: 100
max_steps: 6000
max_minutes: null
batch_size: 32
lr: 0.001
lr_schedule: cosine
lr_min: 1.0e-05
weight_decay: 0.0001
grad_clip: 10.0
explode_threshold: 1000000.0
seed: 0
device: auto
num_workers: 0
val_every: 1
log_every: 20
checkpoint_every: 500
progress: false
tensorboard: true
model:
  latent: dlow
  attention: false
  step_clip: 1.0
  step_head: tanh
  decoder_input: constant
  encoder: range
  front_sector_deg: 200.0
  range_intensity: true
  range_columns: null
  range_convs:
  - - 16
    - 3
    - 1
    - 4
  - - 32
    - 3
    - 1
    - 2
  - - 32
    - 3
    - 2
    - 2
  - - 64
    - 3
    - 2
    - 2
  range_pool:
  - 1
  - 16
  roi_x_range:
  - -8.0
  - 24.0
  roi_y_range:
  - -16.0
  - 16.0
  roi_z_range:
  - -2.0
  - 4.0
  voxel_size: 0.08
  max_voxels: 2048
  point_channels:
  - 32
  - 64
  - 128
  bev_resolution: 0.5
  bev_ground_cells: 4
  bev_convs:
  - - 16
    - 3
    - 2
    - 2
  - - 32
    - 3
    - 2
    - 2
  - - 64
    - 3
    - 2
    - 2
  lidar_hidden: []
  lidar_dim: 128
  velocity_hidden:
  - 32
  velocity_dim: 32
  condition_hidden:
  - 256
  cond_dim: 128
  latent_dim: 64
  map_hidden:
  - 128
  attention_heads: 4
  attention_ff: 128
  decoder_hidden:
  - 128
  h0_hidden: []
  gru_hidden: 128
  output_hidden:
  - 64
loss:
  kl: 0.01
  reconstruction: 1.0
  final: 1.0
  diversity: 1.0
  traversability: 0.0
  reconstruction_mode: nearest
  diversity_mode: dlow
  assignment: nearest
  dlow_sigma: 100.0
  traversability_margin: 0.5
  traversability_samples: 4
augment:
  enabled: true
  p_intensity_scale: 0.0
  intensity_scale:
  - 0.5
  - 1.5
  p_intensity_absent: 0.0
  p_low_rings: 0.3
  low_rings_max: 3
  low_rings_sector_deg:
  - 60.0
  - 360.0
  p_spurious: 0.2
  spurious_range:
  - 0.3
  - 1.0
  spurious_columns:
  - 2
  - 6
  spurious_ring_share: 0.5
  p_columns: 0.3
  column_share: 0.03
  p_odometry: 0.5
  odometry_bias:
  - 0.05
  - 0.03
  odometry_noise:
  - 0.03
  - 0.02
