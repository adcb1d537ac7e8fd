# The generalist recipe's policy (cildrive recipe generalist, docs/generalization.md): a
# small ConvNet that keeps where things are in the image (cil_cnn_m), at 48 x 144, trained
# with brightness, contrast and colour-channel jitter on data from many generated scenes.
# It trains at several hundred images/s on two CPU cores and runs in ~2 ms a frame.
name: generalist
model:
  backbone: cil_cnn_m
  pretrained_path: null
  branching: heads
  input_height: 48
  input_width: 144
  dropout: 0.3
  num_classes: 30
  max_steer_wheel_deg: 540.0
  decode: argmax
  speed_input: false
  speed_head: false
  target_speed: false
  resize: uint8
optim:
  lr: 2.0e-3
  weight_decay: 0.0
  batch_size: 64
  epochs: 5
  schedule: cosine
  warmup_steps: 100
  grad_clip: 5.0
  label_smoothing: 0.0
  speed_loss_weight: 0.0
  target_speed_loss_weight: 1.0
  target_speed_yield_weight: 10.0
data:
  val_fraction: 0.05
  balance: sqrt
  augment: true
  colour_jitter: 0.3
  max_memory_gb: 12.0
train:
  seed: 0
  precision: fp32
  device: auto
  threads: null
  eval_batch_size: 256
