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
  - -2.7358797597719557
  - 3.1093757481847684
- name: q2
  type: revolute
  identified_range:
  - -1.1330028937439725
  - 1.4332840386449415
- name: q3
  type: revolute
  identified_range:
  - -2.9689728937324382
  - 1.2115496565424264
- name: q4
  type: revolute
  identified_range:
  - -4.907550864400861
  - 4.853053655960456
- name: q5
  type: revolute
  identified_range:
  - -1.9991916358193533
  - 2.0734771154337834
- name: q6
  type: revolute
  identified_range:
  - -5.977707237140015
  - 4.82544584776088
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
    alpha: 0.001789930197365172
    a: 1.4291059376931203
    theta: 0.0009128905138416209
    d: 782.0528568437956
  '2':
    alpha: -1.5714341448092544
    a: 319.4124691548847
    theta: -1.5746721892542
    d: 0.3604763032433539
  '3':
    beta: -0.0008747884301493087
    alpha: 0.0011685274553462147
    a: 1075.521582280147
    theta: 0.00177014008584619
    d: 0.0
  '4':
    alpha: -1.5689752475314174
    a: 197.20919067405057
    theta: 0.0031956630796659015
    d: 1144.5006627150462
  '5':
    alpha: 1.5688175178193458
    a: -0.9260457296199344
    theta: -0.004885282684222274
    d: -1.901327229924047
  '6':
    alpha: -1.5690079991053945
    a: 0.6958836459875968
    theta: 0.004075601310573601
    d: 200.91172591837145
  L:
    alpha: 0.0012563891048958159
    a: -0.39897924164556453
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
