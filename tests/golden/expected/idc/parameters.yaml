robot: irb6600
model: complete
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
base_frame: identified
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
    x: 1.4306182386966098
    y: 0.025896795018374105
    z: 2.0984980620911817
    rx: 0.001806483103816353
    ry: 5.155995996654166e-06
    rz: 0.0008917326530423031
  '0':
    theta: 0.0
    d: 0.0
  '1':
    alpha: 0.0
    a: 0.0
    theta: 0.0
    d: 780.0
  '2':
    alpha: -1.5714774102374325
    a: 319.45091227293864
    theta: -1.574609427384847
    d: 0.49255944124726947
  '3':
    beta: -0.0008111454331686393
    alpha: 0.0011893337016923534
    a: 1075.384842808884
    theta: 0.0016874585867820726
    d: 0.0
  '4':
    alpha: -1.5689544904200365
    a: 197.19028954843813
    theta: 0.002942176737073458
    d: 1144.527151216247
  '5':
    alpha: 1.569142146800913
    a: -0.8980706559143562
    theta: -0.004823163142597346
    d: -1.7792191583025263
  '6':
    alpha: -1.5694676403396604
    a: 0.6986644912165104
    theta: 0.0
    d: 200.0
  L:
    alpha: 0.0
    a: 0.0
    theta: -1.5707963267948966
    d: 105.64999999999999
  tool:
    x: 0.10956472257455083
    y: -0.38893039235134064
    z: 0.8621541494027122
    rx: 1.4519872389197214e-05
    ry: 0.0009995206687778042
    rz: 0.003974731000188329
compliance: null
