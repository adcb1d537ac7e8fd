# cildrive scene file (format version 1): parking_lot_dynamic
# Units: metres and radians; x east, y north. Format: docs/scenes.md
format: cildrive-scene
version: 1
name: parking_lot_dynamic
description: 'The parking lot with moving agents: pedestrians cross the western aisle (x = 30 m) at y
  = 10 m and the eastern cross aisle (y = 20.5 m) at x = 72 m, and a car backs out of the empty bay at
  (54.7, 13.9) across the central aisle into the empty bay opposite; each starts once the ego car is within
  14 m.'
nodes:
- id: n0_1
  xy: [0, 20.5]
- id: n1_0
  xy: [30, 0]
- id: n1_1
  xy: [30, 20.5]
- id: n1_2
  xy: [30, 39.5]
- id: n2_0
  xy: [60, 0]
- id: n2_1
  xy: [60, 20.5]
- id: n2_2
  xy: [60, 39.5]
- id: n3_1
  xy: [88, 20.5]
- id: row1_0_ga
  xy: [10, 20.5]
- id: row1_0_gb
  xy: [20, 20.5]
roads:
- id: ring0
  from: n1_0
  to: n2_0
  width: 10
  heading: 0
  segments:
  - {line: 30}
- id: ring1
  from: n2_0
  to: n3_1
  width: 8
  heading: 0
  segments:
  - {line: 18}
  - arc: {radius: 10, angle: 1.5707963267948966}
  - {line: 10.5}
- id: ring2
  from: n3_1
  to: n2_2
  width: 7
  heading: 1.5707963267948966
  segments:
  - {line: 9}
  - arc: {radius: 10, angle: 1.5707963267948966}
  - {line: 18}
- id: ring3
  from: n2_2
  to: n1_2
  width: 6
  heading: 3.141592653589793
  segments:
  - {line: 30}
- id: ring4
  from: n1_2
  to: n0_1
  width: 7
  heading: 3.141592653589793
  segments:
  - {line: 20}
  - arc: {radius: 10, angle: 1.5707963267948966}
  - {line: 9}
- id: ring5
  from: n0_1
  to: n1_0
  width: 8
  heading: -1.5707963267948968
  segments:
  - {line: 10.5}
  - arc: {radius: 10, angle: 1.5707963267948966}
  - {line: 20}
- id: col1_0
  from: n1_0
  to: n1_1
  width: 6
  heading: 1.5707963267948966
  segments:
  - {line: 20.5}
- id: col1_1
  from: n1_1
  to: n1_2
  width: 6
  heading: 1.5707963267948966
  segments:
  - {line: 19}
- id: col2_0
  from: n2_0
  to: n2_1
  width: 7
  heading: 1.5707963267948966
  segments:
  - {line: 20.5}
- id: col2_1
  from: n2_1
  to: n2_2
  width: 7
  heading: 1.5707963267948966
  segments:
  - {line: 19}
- id: row1_0a
  from: n0_1
  to: row1_0_ga
  width: 8
  heading: 0
  segments:
  - {line: 10}
- id: row1_0gate
  from: row1_0_ga
  to: row1_0_gb
  width: 2.7
  heading: 0
  segments:
  - {line: 10}
- id: row1_0b
  from: row1_0_gb
  to: n1_1
  width: 8
  heading: 0
  segments:
  - {line: 10}
- id: row1_1
  from: n1_1
  to: n2_1
  width: 8
  heading: 0
  segments:
  - {line: 30}
- id: row1_2
  from: n2_1
  to: n3_1
  width: 8
  heading: 0
  segments:
  - {line: 28}
intersections:
- id: x_n0_1
  node: n0_1
  polygon:
  - [8.000000000000002, 28.499999999999996]
  - [7.999999999999997, 12.499999999999998]
  - [-8.000000000000002, 12.500000000000004]
  - [-7.999999999999997, 28.5]
- id: x_n1_0
  node: n1_0
  polygon:
  - [37, -9]
  - [23, -9]
  - [23, 9]
  - [37, 9]
- id: x_n1_1
  node: n1_1
  polygon:
  - [23, 12.5]
  - [23, 28.5]
  - [37, 28.5]
  - [37, 12.5]
- id: x_n1_2
  node: n1_2
  polygon:
  - [36.99999999999997, 31.999999999999975]
  - [22.99999999999997, 32.00000000000003]
  - [23.00000000000003, 47.00000000000003]
  - [37.00000000000003, 46.99999999999997]
- id: x_n2_0
  node: n2_0
  polygon:
  - [52.5, 8.999999999999998]
  - [67.5, 9.000000000000002]
  - [67.5, -8.999999999999998]
  - [52.5, -9.000000000000002]
- id: x_n2_1
  node: n2_1
  polygon:
  - [52.5, 12.5]
  - [52.5, 28.5]
  - [67.5, 28.5]
  - [67.5, 12.5]
- id: x_n2_2
  node: n2_2
  polygon:
  - [67.5, 32]
  - [52.5, 32]
  - [52.5, 47]
  - [67.5, 47]
- id: x_n3_1
  node: n3_1
  polygon:
  - [80, 12.5]
  - [80, 28.5]
  - [96, 28.5]
  - [96, 12.5]
obstacles:
- id: gate_wall_row1_0gate_l
  kind: wall
  pose: [15, 23.2, 0]
  size: [10, 2.6]
  height: 2.5
  colour: [0.6, 0.58, 0.55]
  shape: box
- id: gate_wall_row1_0gate_r
  kind: wall
  pose: [15, 17.8, 0]
  size: [10, 2.6]
  height: 2.5
  colour: [0.6, 0.58, 0.55]
  shape: box
- id: pillar0
  kind: pillar
  pose: [5.5, 10.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar1
  kind: pillar
  pose: [13, 10.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar2
  kind: pillar
  pose: [20.5, 10.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar3
  kind: pillar
  pose: [11.5, 30.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar4
  kind: pillar
  pose: [19, 30.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar5
  kind: pillar
  pose: [41, 10.75, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar6
  kind: pillar
  pose: [48.5, 10.75, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar7
  kind: pillar
  pose: [41, 30.5, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar8
  kind: pillar
  pose: [48.5, 30.5, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar9
  kind: pillar
  pose: [65, 10.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar10
  kind: pillar
  pose: [72.5, 10.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar11
  kind: pillar
  pose: [80, 10.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar12
  kind: pillar
  pose: [74, 25.25, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: pillar13
  kind: pillar
  pose: [74, 32.75, 0]
  size: [0.8, 0.8]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: car0
  kind: parked_car
  pose: [11.736146868821143, 6.506959671150427, -1.5827911350017563]
  size: [4.474651792876427, 1.7929283307196968]
  height: 1.6201182985404226
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car2
  kind: parked_car
  pose: [16.836404006366404, 6.44406881947854, -1.5686830179636764]
  size: [4.586257527590307, 1.776016956454048]
  height: 1.5353332012613836
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car4
  kind: parked_car
  pose: [21.675911708098695, 6.4587622763319965, 1.5835625161420812]
  size: [4.320179175457846, 1.7512983439834073]
  height: 1.4368690631046752
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car7
  kind: parked_car
  pose: [9.339710317376534, 13.997916346901118, 1.5530714231009057]
  size: [4.319142276968686, 1.801863693938623]
  height: 1.6496202217426776
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car8
  kind: parked_car
  pose: [11.73764624294156, 14.022878436754915, -1.5857175548542044]
  size: [4.209777186839232, 1.802173917438972]
  height: 1.4755353650333611
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car10
  kind: parked_car
  pose: [16.817535887316915, 14.035294912407373, -1.554911444850702]
  size: [4.413629384365982, 1.817594681289753]
  height: 1.531476953482644
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car11
  kind: parked_car
  pose: [19.2998611814219, 14.068382766219436, -1.5905141270888337]
  size: [4.304707481119565, 1.7578227061085865]
  height: 1.5731935100449217
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car12
  kind: parked_car
  pose: [21.67485113580649, 13.947007481187224, -1.561442433890541]
  size: [4.559590921725057, 1.7503503363737838]
  height: 1.427823446202409
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car13
  kind: parked_car
  pose: [24.317076310105655, 13.935708711059092, -1.5547619345154422]
  size: [4.221794542438799, 1.769977035546648]
  height: 1.4784296973661122
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car14
  kind: parked_car
  pose: [5.313037651885193, 27.018477346859683, -1.575540257220793]
  size: [4.283959047740872, 1.763730985903656]
  height: 1.4129718931921498
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car15
  kind: parked_car
  pose: [7.765908211409416, 26.92447046462475, 1.554665059559564]
  size: [4.436556666301486, 1.7778990508068646]
  height: 1.6234053264885064
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car16
  kind: parked_car
  pose: [10.347216307657476, 27.038522810430806, 1.5731758009934738]
  size: [4.5570765167632015, 1.7918907379872744]
  height: 1.4054982102628266
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car18
  kind: parked_car
  pose: [15.276239246126295, 26.93315062731353, -1.573286825148272]
  size: [4.205896086098289, 1.774682468943899]
  height: 1.6186165830759724
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car19
  kind: parked_car
  pose: [17.708581006702737, 27.040550539136795, 1.5723125242708986]
  size: [4.4391000239818705, 1.8009319545035412]
  height: 1.6449114886201242
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car20
  kind: parked_car
  pose: [20.339022006745697, 27.009001248058635, 1.5581958065184212]
  size: [4.488018712213489, 1.815044031888894]
  height: 1.471054948470743
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car21
  kind: parked_car
  pose: [22.69537215503069, 27.04775029029093, 1.5842669594743406]
  size: [4.203466044669935, 1.7846784349658353]
  height: 1.583727252872731
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car22
  kind: parked_car
  pose: [25.285920264013946, 27.03006415752069, -1.5711798466282014]
  size: [4.421382194948886, 1.83537738792502]
  height: 1.6050349137243891
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car23
  kind: parked_car
  pose: [12.766024206951391, 33.56778268775548, 1.5822121634367656]
  size: [4.397412768058155, 1.8043262307158348]
  height: 1.5753084428086985
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car24
  kind: parked_car
  pose: [15.192702409083873, 33.52013391826249, -1.5798972244015028]
  size: [4.595905677111954, 1.7640078936976544]
  height: 1.5045675618197722
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car27
  kind: parked_car
  pose: [22.727405775326847, 33.438080927168464, 1.583121891398713]
  size: [4.3930350345889275, 1.831769127647092]
  height: 1.5176874220552747
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car29
  kind: parked_car
  pose: [34.793211218366984, 7.436860951407437, 1.5601716037479587]
  size: [4.591895284078695, 1.7794679982118498]
  height: 1.4865762297615341
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car30
  kind: parked_car
  pose: [37.254796805015246, 7.497881556489161, 1.5668739165661714]
  size: [4.518453136453607, 1.8090524840696043]
  height: 1.4358483347268802
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car31
  kind: parked_car
  pose: [39.72708700688838, 7.451640408592877, 1.5703001820391114]
  size: [4.368805730201283, 1.7689721730497274]
  height: 1.5097182230369368
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car32
  kind: parked_car
  pose: [42.211329529626234, 7.5469130194017, -1.5598074627773022]
  size: [4.463803044656551, 1.786464324070949]
  height: 1.4837705357949882
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car33
  kind: parked_car
  pose: [44.800626329365386, 7.575597339187319, -1.5812080506493256]
  size: [4.216830724640065, 1.792833614098476]
  height: 1.4007358146232394
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car34
  kind: parked_car
  pose: [47.27147010595211, 7.46330785349941, 1.5740572423482033]
  size: [4.25272689218426, 1.7909782358204502]
  height: 1.6258815059184701
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car35
  kind: parked_car
  pose: [49.69299600173032, 7.5124504559177385, -1.5613237781463791]
  size: [4.2100315971629065, 1.8228975221241455]
  height: 1.5731826504362287
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car36
  kind: parked_car
  pose: [52.29631011466966, 7.438509328177637, 1.5756711824190863]
  size: [4.494712570983548, 1.8303278248559791]
  height: 1.4502453560332227
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car37
  kind: parked_car
  pose: [54.739065784240175, 7.538008139422143, -1.5517190002963865]
  size: [4.2192202010853865, 1.8126387377467772]
  height: 1.5533525121930116
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car39
  kind: parked_car
  pose: [37.22622761152326, 13.923771106703684, 1.581874786210602]
  size: [4.380147703807433, 1.817561852968741]
  height: 1.5958286213626909
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car42
  kind: parked_car
  pose: [44.663336069668404, 14.067616874797901, 1.5682710754470932]
  size: [4.3622566762014445, 1.8153660815012473]
  height: 1.4520594352090774
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car44
  kind: parked_car
  pose: [49.72645685736677, 13.944083046555212, -1.5765622411508204]
  size: [4.46621527083063, 1.8284645238178028]
  height: 1.5649926576121103
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car45
  kind: parked_car
  pose: [52.29957868062931, 14.055173397496358, 1.583810713766752]
  size: [4.519271200335051, 1.811029431995205]
  height: 1.633060052213201
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car47
  kind: parked_car
  pose: [34.701736984201375, 26.92089531635918, 1.5541287947557019]
  size: [4.332759069689332, 1.7857342549180844]
  height: 1.5842848920865036
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car48
  kind: parked_car
  pose: [37.233081629802186, 26.97353053370742, -1.562542263303476]
  size: [4.454971495929266, 1.7662102994749393]
  height: 1.5133132491228733
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car49
  kind: parked_car
  pose: [39.798548682771454, 26.983413913059717, 1.5712331539628457]
  size: [4.475117284799678, 1.786674738571631]
  height: 1.6238380249468536
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car51
  kind: parked_car
  pose: [44.837364912036314, 26.956217296291562, 1.571528405744019]
  size: [4.288458316744863, 1.7557402471586832]
  height: 1.5313501059419152
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car52
  kind: parked_car
  pose: [47.29793469011458, 26.939017384566853, -1.553423800420748]
  size: [4.4893962422675875, 1.8267965063688107]
  height: 1.5223896458482526
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car56
  kind: parked_car
  pose: [34.80598014386114, 34.01507571203915, -1.5806258704953564]
  size: [4.5940028648641915, 1.7526446190047968]
  height: 1.6105795193854386
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car57
  kind: parked_car
  pose: [37.16745590280477, 34.04929268757981, -1.5516259425982162]
  size: [4.3538751971347605, 1.7744944087418708]
  height: 1.5554450549218806
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car58
  kind: parked_car
  pose: [39.72637773091207, 34.02126103279892, 1.554927885854597]
  size: [4.489015198047059, 1.8347179011091583]
  height: 1.440956104908181
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car60
  kind: parked_car
  pose: [44.78399505309183, 34.06161960454106, -1.5510583219177276]
  size: [4.594564952796611, 1.8309764078374826]
  height: 1.5617820618247737
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car61
  kind: parked_car
  pose: [47.34157726681865, 34.02114547462828, -1.5798993856458792]
  size: [4.4368212727790235, 1.819704170794011]
  height: 1.4996374284259733
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car62
  kind: parked_car
  pose: [49.830614695938905, 33.99228779153461, -1.575391425254159]
  size: [4.50140452917856, 1.7927783346324098]
  height: 1.5932589896431253
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car63
  kind: parked_car
  pose: [52.293088291721034, 34.051244120895014, 1.556493273195335]
  size: [4.4377153462416725, 1.7653506624485862]
  height: 1.5340354154904676
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car64
  kind: parked_car
  pose: [54.7236192821264, 34.02050056564104, -1.5547126032237746]
  size: [4.406167308925041, 1.8103708033614696]
  height: 1.4996791456340541
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car65
  kind: parked_car
  pose: [66.19170068929546, 6.578474200658688, -1.5519070081618447]
  size: [4.281900223130757, 1.802630400503791]
  height: 1.572085840611231
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car66
  kind: parked_car
  pose: [68.68066869802738, 6.514642922838707, 1.5897241596520515]
  size: [4.518542684862981, 1.7564914901613486]
  height: 1.6191458582764913
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car67
  kind: parked_car
  pose: [71.23875867508609, 6.466653603301646, -1.5787219190300699]
  size: [4.459568925357224, 1.8317338336088038]
  height: 1.5346716946425625
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car69
  kind: parked_car
  pose: [76.17227255524932, 6.438563286029337, 1.5612367634174127]
  size: [4.581052377749835, 1.7697173014779513]
  height: 1.555378456100027
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car72
  kind: parked_car
  pose: [71.16511583704857, 14.012367534891695, -1.5776123080000117]
  size: [4.329769887992564, 1.783476004923655]
  height: 1.4787975324384421
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car74
  kind: parked_car
  pose: [76.19792443966858, 13.935378492034172, 1.5666039210835105]
  size: [4.443790859999024, 1.7715205352130399]
  height: 1.5577166575805896
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car75
  kind: parked_car
  pose: [78.72491609669314, 13.958196765433891, -1.5769739141322952]
  size: [4.351687547617197, 1.80299229494268]
  height: 1.6110504367003833
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car77
  kind: parked_car
  pose: [66.00146054970243, 26.43500387784343, -3.1230723822677096]
  size: [4.3362859959816795, 1.8120938098011563]
  height: 1.5674052598772639
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car79
  kind: parked_car
  pose: [65.98623931387748, 31.538353060509944, -0.019485919062403736]
  size: [4.553874808830431, 1.8147775306891136]
  height: 1.6190624894334196
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car80
  kind: parked_car
  pose: [66.07561031129737, 34.097955982120034, 3.1235926855248435]
  size: [4.440248449406985, 1.7698939882301974]
  height: 1.6181671430445708
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car81
  kind: parked_car
  pose: [82.04153806525854, 26.58386068633644, -3.1277732348620972]
  size: [4.586023642837175, 1.7675336177481515]
  height: 1.5398231084684704
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car82
  kind: parked_car
  pose: [82.01354099723638, 29.035069117913, 0.0025375121549111243]
  size: [4.455898802456746, 1.758002275250531]
  height: 1.637900847409535
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car83
  kind: parked_car
  pose: [2.4577098222587805, -6.447968187348323, -1.5619496904666914]
  size: [4.342334618217116, 1.757809003808442]
  height: 1.5487545188757008
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car85
  kind: parked_car
  pose: [7.404103276807835, -6.526617395833099, 1.5694862690543276]
  size: [4.562443353746603, 1.7538629351462782]
  height: 1.4809593505701997
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car86
  kind: parked_car
  pose: [9.967069285585435, -6.436167545014816, 1.5863699120431802]
  size: [4.59014704949291, 1.7890900626939292]
  height: 1.5366772823431227
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car89
  kind: parked_car
  pose: [17.55019679585387, -6.499064355704256, -1.57413410151284]
  size: [4.332515519110102, 1.7714432946182177]
  height: 1.529985972444986
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car91
  kind: parked_car
  pose: [22.599906918365754, -6.447310715910543, -1.5805138988942462]
  size: [4.290801386986988, 1.8002126185358032]
  height: 1.4333771616360567
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car92
  kind: parked_car
  pose: [24.969873575986604, -6.578266459228027, -1.560303481486365]
  size: [4.3203108149917915, 1.7596047981991045]
  height: 1.5230168865928841
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car93
  kind: parked_car
  pose: [32.42919345019724, -7.4330763902485835, -1.557570936656535]
  size: [4.343765788245932, 1.7648773634540376]
  height: 1.4681992524437826
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car95
  kind: parked_car
  pose: [37.59291815236498, -7.5709302081440395, -1.5721394510531275]
  size: [4.555190802220895, 1.745522679104935]
  height: 1.5091599995336673
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car96
  kind: parked_car
  pose: [40.03857964205554, -7.485296954050317, -1.5690577254514253]
  size: [4.4065013854461785, 1.8324873751195976]
  height: 1.4180515519936434
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car99
  kind: parked_car
  pose: [47.40205802837047, -7.444835155920452, 1.5718223097675548]
  size: [4.431875202877954, 1.8136139134979894]
  height: 1.4258765034399608
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car103
  kind: parked_car
  pose: [57.41667669768173, -7.485153741418506, -1.5559317888744906]
  size: [4.401732677208643, 1.7623216211424493]
  height: 1.405613914732921
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car107
  kind: parked_car
  pose: [72.65868285372738, -6.545013381801562, -1.5517264524428243]
  size: [4.293425310275207, 1.8256944183566024]
  height: 1.411538386138247
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car110
  kind: parked_car
  pose: [80.30395662334035, -6.4515143130069275, -1.5754420385946342]
  size: [4.261740946210511, 1.8230073000206068]
  height: 1.5739468242232268
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car111
  kind: parked_car
  pose: [82.73832766109712, -6.449613446513537, -1.571406828405996]
  size: [4.575866628821346, 1.7460316326443233]
  height: 1.6047755432639843
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: car114
  kind: parked_car
  pose: [4.923056673619092, 45.50769030875287, -1.5816245883800395]
  size: [4.3639251514580915, 1.769419548241848]
  height: 1.643268792227449
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car116
  kind: parked_car
  pose: [9.991783820938988, 45.487079008501865, 1.5573505411337134]
  size: [4.339660982482846, 1.74722987514517]
  height: 1.5648253077029883
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car117
  kind: parked_car
  pose: [12.442171125484787, 45.513544326909255, 1.560023516255068]
  size: [4.378271886584875, 1.8363469290337462]
  height: 1.5875347628729182
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car119
  kind: parked_car
  pose: [17.463029482389608, 45.47356673643726, -1.5757529836571913]
  size: [4.4235827418195965, 1.8285165284971776]
  height: 1.4201627866964404
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car120
  kind: parked_car
  pose: [20.042370398388456, 45.51299403912308, 1.5740969212106677]
  size: [4.393119556536877, 1.768646826921229]
  height: 1.4609997180472203
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car122
  kind: parked_car
  pose: [25.053080211635656, 45.49177899252895, -1.5778811122201841]
  size: [4.447027678366991, 1.7848125904502712]
  height: 1.601243915302475
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car124
  kind: parked_car
  pose: [32.5380261494258, 45.06679083915227, -1.580601759833293]
  size: [4.477580265864822, 1.7853733374642102]
  height: 1.5687845232626294
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car125
  kind: parked_car
  pose: [35.05676526485593, 44.98072822489456, -1.588846865855762]
  size: [4.215476181756482, 1.7535507336994252]
  height: 1.482606132647588
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car127
  kind: parked_car
  pose: [40.08102813778348, 44.98737634008372, 1.5639869636362789]
  size: [4.274065963389322, 1.775491310557355]
  height: 1.6389372442165753
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car128
  kind: parked_car
  pose: [42.40344621857513, 45.0705525104854, -1.5630153660833206]
  size: [4.203660266857716, 1.7849901633394203]
  height: 1.5463645143253395
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car130
  kind: parked_car
  pose: [47.49103966738777, 44.99977240771589, 1.5861445144306168]
  size: [4.204757515170669, 1.8241797406386697]
  height: 1.4750439266182378
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car131
  kind: parked_car
  pose: [50.07082994776183, 44.992772462306434, 1.5897501576860327]
  size: [4.512864240901571, 1.8026443060169337]
  height: 1.5799202105258896
  colour: [0.3, 0.32, 0.35]
  shape: box
- id: car132
  kind: parked_car
  pose: [52.47061497756594, 45.050999405045474, 1.5573630553685522]
  size: [4.477664565463018, 1.7954355242052713]
  height: 1.4653415732000894
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car133
  kind: parked_car
  pose: [55.05124395472684, 44.98785452766027, 1.5847852568676761]
  size: [4.434393450656147, 1.7422191634647048]
  height: 1.5663370969739254
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car134
  kind: parked_car
  pose: [57.49680948729163, 45.012038262641425, -1.565214023494978]
  size: [4.353594844680569, 1.7879222937227912]
  height: 1.4189119483470714
  colour: [0.1, 0.3, 0.12]
  shape: box
- id: car135
  kind: parked_car
  pose: [62.81587602918377, 45.435483479941695, -1.5600727956458866]
  size: [4.359995119898305, 1.7666171953822287]
  height: 1.6373420007215365
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car136
  kind: parked_car
  pose: [65.25601258951363, 45.47065706904986, -1.5840709485700721]
  size: [4.2085451309334525, 1.812690099469158]
  height: 1.5126189682419238
  colour: [0.6, 0.45, 0.05]
  shape: box
- id: car137
  kind: parked_car
  pose: [67.798034558334, 45.42600528909816, 1.5698279179409251]
  size: [4.33404748649458, 1.7733750574880294]
  height: 1.5414206184785282
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: car138
  kind: parked_car
  pose: [70.24184723404176, 45.48478469159784, 1.5837122401403492]
  size: [4.340783664711477, 1.794590016990408]
  height: 1.412759781661772
  colour: [0.55, 0.1, 0.1]
  shape: box
- id: car139
  kind: parked_car
  pose: [72.80281442289592, 45.50333054136624, 1.5895914594502254]
  size: [4.242288767011276, 1.7860301694926937]
  height: 1.6308932399083842
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: car140
  kind: parked_car
  pose: [75.30081039870011, 45.56962390621964, 1.5652122916921183]
  size: [4.407320449012053, 1.7949871929475691]
  height: 1.4744772616270234
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car141
  kind: parked_car
  pose: [77.680007399863, 45.465562865128334, 1.5624831401023154]
  size: [4.484392364461828, 1.7937734464187831]
  height: 1.514134685925852
  colour: [0.85, 0.85, 0.82]
  shape: box
- id: car144
  kind: parked_car
  pose: [85.1965489260779, 45.49920142385816, 1.558426232171951]
  size: [4.597082463407264, 1.8319026943016428]
  height: 1.5035372249740606
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: intruding_car0
  kind: parked_car
  pose: [45, -5.75, 1.5707963267948966]
  size: [4.5, 1.8]
  height: 1.5
  colour: [0.7, 0.7, 0.7]
  shape: box
- id: intruding_car1
  kind: parked_car
  pose: [73.75, 15.55, 1.5707963267948966]
  size: [4.5, 1.8]
  height: 1.5
  colour: [0.05, 0.12, 0.4]
  shape: box
- id: intruding_car2
  kind: parked_car
  pose: [64.25, 29, 3.141592653589793]
  size: [4.5, 1.8]
  height: 1.5
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: intruding_car3
  kind: parked_car
  pose: [15, 43.75, -1.5707963267948966]
  size: [4.5, 1.8]
  height: 1.5
  colour: [0.04, 0.04, 0.05]
  shape: box
- id: intruding_pillar0_0
  kind: pillar
  pose: [45, 41.6, 3.141592653589793]
  size: [1, 2.6]
  height: 3
  colour: [0.75, 0.75, 0.72]
  shape: box
- id: intruding_cone1_0
  kind: cone
  pose: [72.06226691706689, 0.9250000000000002, 0]
  size: [0.45, 0.45]
  height: 0.7
  colour: [0.95, 0.4, 0.05]
  shape: cone
- id: intruding_cone1_1
  kind: cone
  pose: [73.26226691706688, 0.9250000000000002, 0]
  size: [0.45, 0.45]
  height: 0.7
  colour: [0.95, 0.4, 0.05]
  shape: cone
- id: intruding_cone1_2
  kind: cone
  pose: [74.46226691706688, 0.9250000000000002, 0]
  size: [0.45, 0.45]
  height: 0.7
  colour: [0.95, 0.4, 0.05]
  shape: cone
- id: wall_s
  kind: wall
  pose: [44, -10.75, 0]
  size: [97.79999999999998, 0.3]
  height: 2.5
  colour: [0.6, 0.58, 0.55]
  shape: box
- id: wall_n
  kind: wall
  pose: [44, 48.75, 0]
  size: [97.79999999999998, 0.3]
  height: 2.5
  colour: [0.6, 0.58, 0.55]
  shape: box
- id: wall_w
  kind: wall
  pose: [-4.750000000000002, 19, 1.5707963267948966]
  size: [59.2, 0.3]
  height: 2.5
  colour: [0.6, 0.58, 0.55]
  shape: box
- id: wall_e
  kind: wall
  pose: [92.75, 19, 1.5707963267948966]
  size: [59.2, 0.3]
  height: 2.5
  colour: [0.6, 0.58, 0.55]
  shape: box
starts:
- id: start0
  pose: [6.946, 0.4786, -0.3103892408002923]
- id: start1
  pose: [9.6463, 39.493, 0.037206090057969377]
- id: start2
  pose: [81.9893, 0.831, 0.4103911190354956]
- id: start3
  pose: [81.2911, 38.9421, -0.3353897103433144]
- id: start4
  pose: [44, 0, 0]
- id: start5
  pose: [45, 20.5, 3.141592653589793]
markings:
- kind: bay_line
  polyline:
  - [10.5, 4]
  - [10.5, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [13, 4]
  - [13, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [15.5, 4]
  - [15.5, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [18, 4]
  - [18, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [20.5, 4]
  - [20.5, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [23, 4]
  - [23, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [25.5, 4]
  - [25.5, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [8, 16.5]
  - [8, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [5.5, 16.5]
  - [5.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [10.5, 16.5]
  - [10.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [13, 16.5]
  - [13, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [15.5, 16.5]
  - [15.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [18, 16.5]
  - [18, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [20.5, 16.5]
  - [20.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [23, 16.5]
  - [23, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [25.5, 16.5]
  - [25.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [4, 24.5]
  - [4, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [6.5, 24.5]
  - [6.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [9, 24.5]
  - [9, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [11.5, 24.5]
  - [11.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [14, 24.5]
  - [14, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [16.5, 24.5]
  - [16.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [19, 24.5]
  - [19, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [21.5, 24.5]
  - [21.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [24, 24.5]
  - [24, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [26.5, 24.5]
  - [26.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [14, 36]
  - [14, 31]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [11.5, 36]
  - [11.5, 31]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [16.5, 36]
  - [16.5, 31]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [19, 36]
  - [19, 31]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [21.5, 36]
  - [21.5, 31]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [24, 36]
  - [24, 31]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [26.5, 36]
  - [26.5, 31]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [33.5, 5]
  - [33.5, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [36, 5]
  - [36, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [38.5, 5]
  - [38.5, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [41, 5]
  - [41, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [43.5, 5]
  - [43.5, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [46, 5]
  - [46, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [48.5, 5]
  - [48.5, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [51, 5]
  - [51, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [53.5, 5]
  - [53.5, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [56, 5]
  - [56, 10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [36, 16.5]
  - [36, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [33.5, 16.5]
  - [33.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [38.5, 16.5]
  - [38.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [41, 16.5]
  - [41, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [43.5, 16.5]
  - [43.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [46, 16.5]
  - [46, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [48.5, 16.5]
  - [48.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [51, 16.5]
  - [51, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [53.5, 16.5]
  - [53.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [56, 16.5]
  - [56, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [33.5, 24.5]
  - [33.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [36, 24.5]
  - [36, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [38.5, 24.5]
  - [38.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [41, 24.5]
  - [41, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [43.5, 24.5]
  - [43.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [46, 24.5]
  - [46, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [48.5, 24.5]
  - [48.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [51, 24.5]
  - [51, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [53.5, 24.5]
  - [53.5, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [56, 24.5]
  - [56, 29.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [36, 36.5]
  - [36, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [33.5, 36.5]
  - [33.5, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [38.5, 36.5]
  - [38.5, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [41, 36.5]
  - [41, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [43.5, 36.5]
  - [43.5, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [46, 36.5]
  - [46, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [48.5, 36.5]
  - [48.5, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [51, 36.5]
  - [51, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [53.5, 36.5]
  - [53.5, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [56, 36.5]
  - [56, 31.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [65, 4]
  - [65, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [67.5, 4]
  - [67.5, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [70, 4]
  - [70, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [72.5, 4]
  - [72.5, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [75, 4]
  - [75, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [77.5, 4]
  - [77.5, 9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [67.5, 16.5]
  - [67.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [65, 16.5]
  - [65, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [70, 16.5]
  - [70, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [72.5, 16.5]
  - [72.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [75, 16.5]
  - [75, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [77.5, 16.5]
  - [77.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [80, 16.5]
  - [80, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [82.5, 16.5]
  - [82.5, 11.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [63.5, 27.75]
  - [68.5, 27.75]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [63.5, 25.25]
  - [68.5, 25.25]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [63.5, 30.25]
  - [68.5, 30.25]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [63.5, 32.75]
  - [68.5, 32.75]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [63.5, 35.25]
  - [68.5, 35.25]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [84.5, 25.25]
  - [79.5, 25.25]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [84.5, 27.75]
  - [79.5, 27.75]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [84.5, 30.25]
  - [79.5, 30.25]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [3.75, -4]
  - [3.75, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [1.25, -4]
  - [1.25, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [6.25, -4]
  - [6.25, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [8.75, -4]
  - [8.75, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [11.25, -4]
  - [11.25, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [13.75, -4]
  - [13.75, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [16.25, -4]
  - [16.25, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [18.75, -4]
  - [18.75, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [21.25, -4]
  - [21.25, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [23.75, -4]
  - [23.75, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [26.25, -4]
  - [26.25, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [33.75, -5]
  - [33.75, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [31.25, -5]
  - [31.25, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [36.25, -5]
  - [36.25, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [38.75, -5]
  - [38.75, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [41.25, -5]
  - [41.25, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [43.75, -5]
  - [43.75, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [46.25, -5]
  - [46.25, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [48.75, -5]
  - [48.75, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [51.25, -5]
  - [51.25, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [53.75, -5]
  - [53.75, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [56.25, -5]
  - [56.25, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [58.75, -5]
  - [58.75, -10]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [66.5, -4]
  - [66.5, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [64, -4]
  - [64, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [69, -4]
  - [69, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [71.5, -4]
  - [71.5, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [74, -4]
  - [74, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [76.5, -4]
  - [76.5, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [79, -4]
  - [79, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [81.5, -4]
  - [81.5, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [84, -4]
  - [84, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [86.5, -4]
  - [86.5, -9]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [1.25, 43]
  - [1.25, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [3.75, 43]
  - [3.75, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [6.25, 43]
  - [6.25, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [8.75, 43]
  - [8.75, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [11.25, 43]
  - [11.25, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [13.75, 43]
  - [13.75, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [16.25, 43]
  - [16.25, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [18.75, 43]
  - [18.75, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [21.25, 43]
  - [21.25, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [23.75, 43]
  - [23.75, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [26.25, 43]
  - [26.25, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [28.75, 43]
  - [28.75, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [31.25, 42.5]
  - [31.25, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [33.75, 42.5]
  - [33.75, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [36.25, 42.5]
  - [36.25, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [38.75, 42.5]
  - [38.75, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [41.25, 42.5]
  - [41.25, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [43.75, 42.5]
  - [43.75, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [46.25, 42.5]
  - [46.25, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [48.75, 42.5]
  - [48.75, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [51.25, 42.5]
  - [51.25, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [53.75, 42.5]
  - [53.75, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [56.25, 42.5]
  - [56.25, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [58.75, 42.5]
  - [58.75, 47.5]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [61.5, 43]
  - [61.5, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [64, 43]
  - [64, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [66.5, 43]
  - [66.5, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [69, 43]
  - [69, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [71.5, 43]
  - [71.5, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [74, 43]
  - [74, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [76.5, 43]
  - [76.5, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [79, 43]
  - [79, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [81.5, 43]
  - [81.5, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [84, 43]
  - [84, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: bay_line
  polyline:
  - [86.5, 43]
  - [86.5, 48]
  width: 0.1
  colour: [0.85, 0.85, 0.8]
- kind: lane_line
  polyline:
  - [-3.35, 20.35]
  - [-3.3497, 29.5422]
  - [-3.2791, 30.8717]
  - [-3.0935, 32.1033]
  - [-2.8392, 33.1567]
  - [-2.4113, 34.4169]
  - [-1.899, 35.5523]
  - [-1.191, 36.7787]
  - [-0.4106, 37.8568]
  - [0.0189, 38.3653]
  - [0.6482, 39.0268]
  - [1.6432, 39.9106]
  - [2.793, 40.7373]
  - [3.3621, 41.0826]
  - [4.1693, 41.5092]
  - [5.4742, 42.0592]
  - [6.7472, 42.4475]
  - [7.6398, 42.6395]
  - [8.3824, 42.7514]
  - [9.2919, 42.831]
  - [10.0005, 42.85]
  - [29.85, 42.85]
  - [29.85, 42.35]
  - [60.15, 42.35]
  - [60.15, 42.85]
  - [78.0422, 42.8497]
  - [79.0402, 42.8092]
  - [80.0319, 42.6943]
  - [81.0122, 42.5055]
  - [81.8941, 42.2692]
  - [82.8375, 41.9425]
  - [83.5295, 41.6508]
  - [84.4221, 41.2036]
  - [85.207, 40.7373]
  - [85.8275, 40.3142]
  - [86.6137, 39.699]
  - [87.3518, 39.0268]
  - [87.9811, 38.3653]
  - [88.4639, 37.79]
  - [89.0541, 36.9849]
  - [89.5826, 36.1379]
  - [90.0092, 35.3307]
  - [90.4113, 34.4169]
  - [90.6682, 33.7112]
  - [90.9264, 32.8355]
  - [91.0935, 32.1033]
  - [91.2408, 31.2023]
  - [91.331, 30.2081]
  - [91.35, 20.35]
  - [91.85, 20.35]
  - [91.8466, 9.7036]
  - [91.7857, 8.6697]
  - [91.6877, 7.8874]
  - [91.4335, 6.6299]
  - [91.1441, 5.6354]
  - [90.7812, 4.6654]
  - [90.3021, 3.6381]
  - [89.7923, 2.7365]
  - [89.0696, 1.6765]
  - [88.4166, 0.8725]
  - [87.7054, 0.1196]
  - [86.8649, -0.6409]
  - [86.0449, -1.2737]
  - [85.18, -1.8433]
  - [84.0532, -2.4569]
  - [83.1054, -2.8744]
  - [82.129, -3.22]
  - [81.0341, -3.5133]
  - [80.0158, -3.7023]
  - [78.9862, -3.8146]
  - [78.0485, -3.8497]
  - [59.85, -3.85]
  - [59.85, -4.85]
  - [30.15, -4.85]
  - [30.15, -3.85]
  - [9.9515, -3.8497]
  - [8.9162, -3.8073]
  - [7.8874, -3.6877]
  - [6.9659, -3.5133]
  - [6.2018, -3.3188]
  - [5.3091, -3.0312]
  - [4.5752, -2.7432]
  - [3.7252, -2.3468]
  - [3.0328, -1.9697]
  - [2.2386, -1.4707]
  - [1.5985, -1.0105]
  - [0.8725, -0.4166]
  - [0.2946, 0.1196]
  - [-0.4166, 0.8725]
  - [-1.0105, 1.5985]
  - [-1.4707, 2.2386]
  - [-1.9697, 3.0328]
  - [-2.3468, 3.7252]
  - [-2.7432, 4.5752]
  - [-3.22, 5.871]
  - [-3.5133, 6.9659]
  - [-3.7361, 8.2293]
  - [-3.8442, 9.6058]
  - [-3.85, 20.35]
  - [-3.35, 20.35]
  width: 0.12
  colour: [0.8, 0.55, 0.02]
- kind: lane_line
  polyline:
  - [84.6415, 29.8315]
  - [84.5179, 30.8176]
  - [84.4012, 31.301]
  - [84.1901, 31.9294]
  - [83.7588, 32.8249]
  - [83.199, 33.646]
  - [82.523, 34.3746]
  - [81.7459, 34.9943]
  - [80.8852, 35.4912]
  - [79.96, 35.8543]
  - [78.9911, 36.0755]
  - [78.1658, 36.1477]
  - [63.35, 36.15]
  - [63.35, 24.35]
  - [84.65, 24.35]
  - [84.6415, 29.8315]
  width: 0.12
  colour: [0.8, 0.55, 0.02]
- kind: lane_line
  polyline:
  - [78.1533, 3.8522]
  - [79.0679, 3.9437]
  - [79.8127, 4.1235]
  - [80.6683, 4.4593]
  - [81.3365, 4.8341]
  - [81.953, 5.2891]
  - [82.6109, 5.9308]
  - [83.0811, 6.5358]
  - [83.5407, 7.3317]
  - [83.7246, 7.7533]
  - [83.9199, 8.3344]
  - [84.0563, 8.9321]
  - [84.1325, 9.5404]
  - [84.15, 16.65]
  - [63.35, 16.65]
  - [63.35, 3.85]
  - [78.1533, 3.8522]
  width: 0.12
  colour: [0.8, 0.55, 0.02]
- kind: lane_line
  polyline:
  - [56.65, 4.85]
  - [56.65, 16.65]
  - [32.85, 16.65]
  - [32.85, 4.85]
  - [56.65, 4.85]
  width: 0.12
  colour: [0.8, 0.55, 0.02]
- kind: lane_line
  polyline:
  - [56.65, 24.35]
  - [56.65, 36.65]
  - [32.85, 36.65]
  - [32.85, 24.35]
  - [56.65, 24.35]
  width: 0.12
  colour: [0.8, 0.55, 0.02]
- kind: lane_line
  polyline:
  - [9.85, 16.65]
  - [3.85, 16.65]
  - [3.8522, 9.8467]
  - [3.8809, 9.3877]
  - [3.9722, 8.7815]
  - [4.1235, 8.1873]
  - [4.2754, 7.7533]
  - [4.5276, 7.1944]
  - [4.7525, 6.7933]
  - [5.0979, 6.2868]
  - [5.3891, 5.9308]
  - [5.8171, 5.492]
  - [6.2868, 5.0979]
  - [7.0589, 4.5992]
  - [7.8967, 4.2212]
  - [8.7815, 3.9722]
  - [9.6935, 3.8579]
  - [27.15, 3.85]
  - [27.15, 16.65]
  - [20.15, 16.65]
  - [20.15, 19.3]
  - [16.3455, 19.3]
  - [9.85, 19.3]
  - [9.85, 16.65]
  width: 0.12
  colour: [0.8, 0.55, 0.02]
- kind: lane_line
  polyline:
  - [9.85, 24.35]
  - [9.85, 21.7]
  - [13.6545, 21.7]
  - [20.15, 21.7]
  - [20.15, 24.35]
  - [27.15, 24.35]
  - [27.15, 36.15]
  - [9.6685, 36.1415]
  - [8.8453, 36.0487]
  - [7.8821, 35.8035]
  - [7.1148, 35.4912]
  - [6.2541, 34.9943]
  - [5.7256, 34.594]
  - [5.3569, 34.2603]
  - [5.0142, 33.9]
  - [4.6008, 33.3817]
  - [4.3258, 32.9674]
  - [4.0088, 32.3852]
  - [3.8099, 31.9294]
  - [3.5988, 31.301]
  - [3.4245, 30.4911]
  - [3.3523, 29.6658]
  - [3.35, 24.35]
  - [9.85, 24.35]
  width: 0.12
  colour: [0.8, 0.55, 0.02]
ground:
  offroad: concrete
  patches: []
area:
  add: []
  subtract:
  - - [-3.9807389066887877, 20.892068561318244]
    - [-3.9231411216129217, 21.280361288064512]
    - [-3.8277613429288357, 21.661138709017848]
    - [-3.6955181300451474, 22.03073372946036]
    - [-3.52768505739342, 22.38558694730399]
    - [-3.5000010000000032, 22.4317750066665]
    - [-3.5000010000000032, 22.000000000000004]
    - [-3.5000010000000032, 21.250000000000004]
    - [-3.5000010000000037, 21.000000000000004]
    - [-3.5000010000000037, 20.500001]
    - [-3.9999999508731503, 20.500001]
  - - [29.509914298352196, -4.975923633360985]
    - [29.02454838991936, -4.903926402016152]
    - [28.54857661372769, -4.784701678661045]
    - [28.08658283817455, -4.619397662556434]
    - [27.64301631587001, -4.409606321741776]
    - [27.22214883490199, -4.157348061512727]
    - [27.009990882206292, -4.0000010000000055]
    - [29.999999, -4.000001000000006]
    - [29.999999, -4.99999995087315]
  - - [30.34305999115346, 42.98314654335269]
    - [30.682816127056448, 42.93274848141131]
    - [31.015996370390617, 42.84929117506273]
    - [31.339392013277816, 42.733578363789505]
    - [31.64988857889099, 42.586724425219245]
    - [31.794577872632264, 42.500001]
    - [31.000000000000085, 42.500001]
    - [30.75, 42.500001000000005]
    - [30.000001, 42.500001000000005]
    - [30.000001, 42.99999995087315]
  - - [62.777851165098014, -4.157348061512726]
    - [62.356983684129986, -4.409606321741775]
    - [61.91341716182545, -4.619397662556434]
    - [61.45142338627231, -4.784701678661045]
    - [60.97545161008064, -4.903926402016152]
    - [60.49008570164781, -4.975923633360984]
    - [60.000001, -4.999999950873151]
    - [60.000001, -4.000001]
    - [62.99000911779372, -4.000001]
  - - [58.350111421109006, 42.586724425219245]
    - [58.660607986722184, 42.733578363789505]
    - [58.98400362960938, 42.84929117506273]
    - [59.31718387294355, 42.93274848141131]
    - [59.65694000884654, 42.98314654335269]
    - [59.999999, 42.99999995087315]
    - [59.999999, 42.500001]
    - [58.20542212736773, 42.500001]
  - - [91.52768505739341, 22.38558694730399]
    - [91.69551813004514, 22.030733729460362]
    - [91.82776134292884, 21.661138709017848]
    - [91.92314112161291, 21.280361288064515]
    - [91.98073890668879, 20.892068561318244]
    - [91.99999995087315, 20.500001]
    - [91.500001, 20.500001]
    - [91.500001, 22.431775006666495]
  - - [13.695518130045148, 18.96926627053964]
    - [13.52768505739342, 18.61441305269601]
    - [13.325878449210181, 18.27771906792159]
    - [13.092041813450948, 17.962426863345417]
    - [12.82842712474619, 17.67157287525381]
    - [12.537573136654583, 17.407958186549052]
    - [12.222280932078409, 17.17412155078982]
    - [11.885586947303992, 16.97231494260658]
    - [11.530733729460358, 16.804481869954852]
    - [11.16113870901785, 16.672238657071166]
    - [10.780361288064514, 16.57685887838708]
    - [10.392068561318244, 16.51926109331121]
    - [10.000001, 16.50000004912685]
    - [10.000001, 19.149998999999998]
    - [13.760185334674853, 19.149998999999998]
  - - [10.39206856131824, 24.48073890668879]
    - [10.780361288064514, 24.42314112161292]
    - [11.161138709017848, 24.327761342928834]
    - [11.53073372946036, 24.195518130045148]
    - [11.88558694730399, 24.02768505739342]
    - [12.222280932078407, 23.825878449210183]
    - [12.537573136654583, 23.592041813450948]
    - [12.82842712474619, 23.32842712474619]
    - [13.092041813450948, 23.037573136654583]
    - [13.325878449210181, 22.72228093207841]
    - [13.52768505739342, 22.38558694730399]
    - [13.695518130045146, 22.030733729460362]
    - [13.760185334674851, 21.850001000000002]
    - [10.000001, 21.850001000000002]
    - [10.000001, 24.49999995087315]
  - - [19.607931438681756, 16.51926109331121]
    - [19.219638711935488, 16.57685887838708]
    - [18.838861290982152, 16.672238657071166]
    - [18.46926627053964, 16.804481869954852]
    - [18.11441305269601, 16.97231494260658]
    - [17.77771906792159, 17.174121550789817]
    - [17.462426863345417, 17.407958186549052]
    - [17.17157287525381, 17.67157287525381]
    - [16.907958186549052, 17.962426863345417]
    - [16.67412155078982, 18.27771906792159]
    - [16.47231494260658, 18.61441305269601]
    - [16.304481869954852, 18.96926627053964]
    - [16.23981466532515, 19.149998999999998]
    - [19.999999, 19.149998999999998]
    - [19.999999, 16.50000004912685]
  - - [16.304481869954852, 22.03073372946036]
    - [16.47231494260658, 22.38558694730399]
    - [16.674121550789817, 22.72228093207841]
    - [16.907958186549052, 23.03757313665458]
    - [17.17157287525381, 23.32842712474619]
    - [17.462426863345417, 23.592041813450948]
    - [17.77771906792159, 23.82587844921018]
    - [18.11441305269601, 24.02768505739342]
    - [18.469266270539638, 24.195518130045144]
    - [18.838861290982152, 24.327761342928834]
    - [19.219638711935485, 24.42314112161292]
    - [19.607931438681756, 24.48073890668879]
    - [19.999999, 24.49999995087315]
    - [19.999999, 21.850001000000002]
    - [16.23981466532515, 21.850001000000002]
agents:
- id: walker_west
  kind: pedestrian
  path:
  - [25, 10]
  - [35, 10]
  speed: 1.3
  start: {time: 0, ego_within: 14}
  repeat: once
  reverse: false
  size: [0.45, 0.6]
  height: 1.75
  colour: [0.12, 0.25, 0.6]
- id: walker_east
  kind: pedestrian
  path:
  - [72.5, 15]
  - [72.5, 26]
  speed: 1.2
  start: {time: 0, ego_within: 14}
  repeat: once
  reverse: false
  size: [0.45, 0.6]
  height: 1.75
  colour: [0.12, 0.25, 0.6]
- id: backing_car
  kind: car
  path:
  - [54.7, 13.9]
  - [54.7, 27]
  speed: 1
  start: {time: 0, ego_within: 14}
  repeat: once
  reverse: true
  size: [4.4, 1.8]
  height: 1.5
  colour: [0.1, 0.3, 0.55]
