robot: irb6600
model: thesis
units:
  length: mm
  angle: rad
convention: 'modified DH (Khalil-Dombre): i-1_T_i = [Rot(y, beta)] Rot(x, alpha) Trans(x,
  a) Rot(z, theta + q) Trans(z, d); base = base_fixed Trans(x,y,z) Rot(x,rx) Rot(y,ry)
  Rot(z,rz) Rot(z,theta0) Trans(z,d0); tool = link L then Trans(x,y,z) Rot(x,rx) Rot(y,ry)
  Rot(z,rz) tool_fixed'
joints:
- name: q1
  type: revolute
  identified_range:
  - -3.138039465124587
  - 3.1093757481847684
- name: q2
  type: revolute
  identified_range:
  - -1.1330028937439725
  - 1.4332840386449415
- name: q3
  type: revolute
  identified_range:
  - -3.1375849054661247
  - 1.2115496565424264
- name: q4
  type: revolute
  identified_range:
  - -5.2343010135904855
  - 5.144511027237081
- name: q5
  type: revolute
  identified_range:
  - -2.0939595662181736
  - 2.0826642831943922
- name: q6
  type: revolute
  identified_range:
  - -6.264074755544262
  - 6.282468657246529
base_frame: given
tip_orientation_std_mrad: null
base_fixed:
  xyz_mm:
  - 0.0
  - 0.0
  - 0.0
  rpy_rad:
  - 0.0
  - -0.0
  - 0.0
tool_fixed:
  xyz_mm:
  - 0.0
  - 0.0
  - 0.0
  rpy_rad:
  - 0.0
  - -0.0
  - 0.0
links:
  base:
    x: 0.0
    y: 0.0
    z: 0.0
    rx: 0.0
    ry: 0.0
    rz: 0.0
  '0':
    theta: 0.0
    d: 0.0
  '1':
    alpha: 0.0017944334990558871
    a: 1.438912006807451
    theta: 0.0008944517003101497
    d: 782.0946232321049
  '2':
    alpha: -1.5714785167439047
    a: 319.45072014148474
    theta: -1.5746092764267974
    d: 0.4921984865381507
  '3':
    beta: -0.0008127771884958394
    alpha: 0.0011916338117656678
    a: 1075.385998074777
    theta: 0.0016897295549661722
    d: 0.0
  '4':
    alpha: -1.5689579029349041
    a: 197.1920801911821
    theta: 0.0029221821845258175
    d: 1144.5264694789093
  '5':
    alpha: 1.5691396437300449
    a: -0.8980221563097976
    theta: -0.004822924774409415
    d: -1.778449487049283
  '6':
    alpha: -1.5694694070892186
    a: 0.6993203645383144
    theta: 0.003984874301388101
    d: 200.86313794453667
  L:
    alpha: 0.0010042507181007329
    a: -0.3888430661078842
    theta: -1.5707963267948966
    d: 105.64999999999999
  tool:
    x: 0.0
    y: 0.0
    z: 0.0
    rx: 0.0
    ry: 0.0
    rz: 0.0
compliance: null
