# The paper's configuration, exactly (Ahn and Park, section III): InceptionResNetV2 on the
# full 360 x 120 camera image, 50 % dropout, a 30-way fully connected layer and softmax per
# driving purpose (four separate networks, F_d = {F_s, F_l, F_r, F_f}), Adam at 1e-5,
# categorical cross-entropy, batch 128, 30 epochs, no data augmentation, argmax decoding.
# Meant for a GPU: on a two-core CPU it trains at a few images per second.
name: paper
model:
  backbone: inception_resnet_v2
  pretrained_path: null
  branching: networks
  input_height: 120
  input_width: 360
  dropout: 0.5
  num_classes: 30
  max_steer_wheel_deg: 540.0
  decode: argmax
  speed_input: false
  speed_head: false
  target_speed: false
  resize: uint8
optim:
  lr: 1.0e-5
  weight_decay: 0.0
  batch_size: 128
  epochs: 30
  schedule: constant
  warmup_steps: 0
  grad_clip: null
  label_smoothing: 0.0
  speed_loss_weight: 0.0
  target_speed_loss_weight: 1.0
  target_speed_yield_weight: 10.0
data:
  val_fraction: 0.1
  balance: none
  augment: false
  max_memory_gb: 16.0
train:
  seed: 0
  precision: auto
  device: auto
  threads: null
  eval_batch_size: 128
