# A policy that learns to drive on a two-core CPU in minutes: a small timm ResNet on the
# camera image at half resolution (180 x 60), one shared backbone with a head per driving
# purpose, bf16 autocast where the CPU has it. Same classes and loss as the paper.
name: cpu
model:
  backbone: test_resnet
  pretrained_path: null
  branching: heads
  input_height: 60
  input_width: 180
  dropout: 0.5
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
  epochs: 3
  schedule: cosine
  warmup_steps: 100
  grad_clip: 5.0
  label_smoothing: 0.0
  speed_loss_weight: 0.0
  target_speed_loss_weight: 1.0
  target_speed_yield_weight: 10.0
data:
  val_fraction: 0.1
  balance: sqrt
  augment: true
  max_memory_gb: 8.0
train:
  seed: 0
  precision: auto
  device: auto
  threads: null
  eval_batch_size: 256
