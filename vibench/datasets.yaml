# vibench dataset registry (shipped with the package; the top-level datasets.yaml links here).
#
# Each entry:
#   loader:     a dataset loader registered by a plugin (`vibench datasets` lists them)
#   root:       where the dataset lives; ${VAR} and ~ are expanded. Default: ${VIBENCH_DATA}/<name>,
#               and VIBENCH_DATA defaults to ~/.vibench/data. `--data-root DIR` overrides it.
#   sequences:  vibench's sequence name -> folder name under the root
#   rates:      declared sensor rates in Hz (checked by `vibench data check`)
#   splits:     per task (apr, rpr), named splits with `train` and `test` sequence lists and an
#               optional `val` list; without `val`, validation is the last `validation.fraction`
#               of every training sequence, contiguous in time. Test sequences are never used for
#               model selection.
# Add your own datasets in a file named by VIBENCH_DATASETS (or --datasets); its entries are
# merged over these.
version: 1
datasets:
  euroc:
    loader: euroc
    summary: EuRoC MAV, Firefly MAV flights in a machine hall (MH) and a Vicon room (V1, V2)
    source: https://www.research-collection.ethz.ch/handle/20.500.11850/690084 (ETH ASL; ASL-format zips, one folder per sequence holding mav0/)
    rates: {camera: 20, imu: 200, groundtruth: 200}
    sequences:
      MH_01: MH_01_easy
      MH_02: MH_02_easy
      MH_03: MH_03_medium
      MH_04: MH_04_difficult
      MH_05: MH_05_difficult
      V1_01: V1_01_easy
      V1_02: V1_02_medium
      V1_03: V1_03_difficult
      V2_01: V2_01_easy
      V2_02: V2_02_medium
      V2_03: V2_03_difficult
    splits:
      apr:
        # The paper's text names MH_05 as a test sequence but its tables report MH_02 and MH_04;
        # MH_05 is also a training sequence there, and testing on it would be leakage. vibench
        # follows the tables.
        default: {train: [MH_01, MH_03, MH_05], test: [MH_02, MH_04]}
      rpr:
        default:
          train: [MH_01, MH_03, MH_05, V1_02, V2_01, V2_03]
          test: [MH_02, MH_04, V1_01, V1_03, V2_02]
        # the apr setting's sequences, for the IMUNet row of the paper's Table 1 (table_results1)
        machine-hall: {train: [MH_01, MH_03, MH_05], test: [MH_02, MH_04]}
    # The paper's ATE table (table_results6) is "cross-validated and evaluated on all testing
    # sequences" without saying how; two readings are generated (vibench/data/cross_validation.py):
    # default-swapped (two folds with default: each sequence tested once, 5-6 training
    # sequences as in the paper's split) and loo-<sequence> (leave one sequence out: 10 training
    # sequences). experiments/paper-euroc-cv.yaml runs the two-fold reading.
    cross_validation:
      rpr: [swap default, leave-one-out]
    validation: {fraction: 0.1}
    # `vibench data fetch euroc`. ETH ASL now hosts EuRoC on the ETH Research Collection
    # (doi:10.3929/ethz-b-000690084, https://www.research-collection.ethz.ch/handle/20.500.11850/690084;
    # the dataset page, ethz-asl.github.io _datasets/euroc_mav.md, says "All dataset files are now
    # hosted on the ETH Research Collection"): one zip per room, each holding <SEQ>/<SEQ>.zip (the
    # ASL-format zip, mav0/ at its top) and <SEQ>.bag. Bitstream ids, sizes and md5s below are the
    # Research Collection's (its DSpace REST API, /server/api/core/items/<id>/bundles), as read by
    # public download scripts (e.g. the cuVSLAM dataset preparation, issue nvidia-isaac/cuVSLAM#34);
    # vibench could not reach the host from its build machines, so they are not re-checked here.
    # The per-sequence zips themselves carry no published checksum: fetching one sequence reads its
    # room zip's directory by byte ranges and downloads only <SEQ>.zip (CRC-32 from that directory,
    # sha256 recorded: trust on first use); with whole_bundles, the room zip itself (md5-checked).
    # `--from URL_OR_DIR` looks the per-sequence zip up by its name (V1_01_easy.zip), as the old
    # per-sequence host published it (robotics.ethz.ch/~asl-datasets/ijrr_euroc_mav_dataset/
    # <room>/<SEQ>/<SEQ>.zip, gone in 2026), or a room zip by its name in a local folder.
    download:
      base: https://www.research-collection.ethz.ch/server/api/core/bitstreams/
      about: >-
        from the ETH Research Collection (one zip per room, md5 from its repository; a sequence's
        own zip is taken out of it)
      bundles:
        machine_hall.zip: {path: 7b2419c1-62b5-4714-b7f8-485e5fe3e5fe/content, size: 12683729426, md5: 363f5c2502b469cdd97ef85997714806}
        vicon_room1.zip: {path: 02ecda9a-298f-498b-970c-b7c44334d880/content, size: 6042263426, md5: 5ce06b405827e453a82523d3ca9c2fd0}
        vicon_room2.zip: {path: ea12bc01-3677-4b4c-853d-87c7870b8c44/content, size: 6013384949, md5: c6347f4e0476aaa9a43a919c163c49c5}
      files:
        MH_01: {path: machine_hall/MH_01_easy/MH_01_easy.zip, in: machine_hall.zip}
        MH_02: {path: machine_hall/MH_02_easy/MH_02_easy.zip, in: machine_hall.zip}
        MH_03: {path: machine_hall/MH_03_medium/MH_03_medium.zip, in: machine_hall.zip}
        MH_04: {path: machine_hall/MH_04_difficult/MH_04_difficult.zip, in: machine_hall.zip}
        MH_05: {path: machine_hall/MH_05_difficult/MH_05_difficult.zip, in: machine_hall.zip}
        V1_01: {path: vicon_room1/V1_01_easy/V1_01_easy.zip, in: vicon_room1.zip}
        V1_02: {path: vicon_room1/V1_02_medium/V1_02_medium.zip, in: vicon_room1.zip}
        V1_03: {path: vicon_room1/V1_03_difficult/V1_03_difficult.zip, in: vicon_room1.zip}
        V2_01: {path: vicon_room2/V2_01_easy/V2_01_easy.zip, in: vicon_room2.zip}
        V2_02: {path: vicon_room2/V2_02_medium/V2_02_medium.zip, in: vicon_room2.zip}
        V2_03: {path: vicon_room2/V2_03_difficult/V2_03_difficult.zip, in: vicon_room2.zip}

  tumvi:
    loader: tumvi
    summary: TUM-VI, hand-held stereo + IMU rig (room sequences, motion capture over the whole trajectory)
    source: https://cvg.cit.tum.de/data/datasets/visual-inertial-dataset (EuRoC-format export, 512x512, CC BY 4.0)
    rates: {camera: 20, imu: 200, groundtruth: 120}
    # Only the six room sequences: the publisher gives motion-capture ground truth "for the entire
    # trajectory" only there; corridor, magistrale, outdoors and slides have it at the start and
    # the end alone, so no pose regression (absolute or relative) can be trained or scored along
    # them. The rooms share one scene (the motion-capture room), so absolute pose regression is
    # offered too. The split is vibench's (the publisher defines none): rooms 1-4 train, 5-6 test.
    sequences:
      room1: dataset-room1_512_16
      room2: dataset-room2_512_16
      room3: dataset-room3_512_16
      room4: dataset-room4_512_16
      room5: dataset-room5_512_16
      room6: dataset-room6_512_16
    splits:
      apr:
        default: {train: [room1, room2, room3, room4], test: [room5, room6]}
      rpr:
        default: {train: [room1, room2, room3, room4], test: [room5, room6]}
    validation: {fraction: 0.1}
    # `vibench data fetch tumvi`: one tar per sequence (dataset-<seq>_512_16/mav0/...), each with
    # the publisher's <tar>.md5 beside it (read at fetch time). URL pattern and .md5 files as in
    # public download scripts (basalt's README, the rerun TUM-VI example; cdn3.vision.in.tum.de
    # redirects to cdn2); room1's size (HTTP HEAD) and md5 (its .md5 file) as those scripts show
    # them. Not re-checked from vibench's build machines (no route to the host).
    download:
      base: https://cdn2.vision.in.tum.de/tumvi/exported/euroc/512_16/
      about: TUM-VI EuRoC-format export, 512x512; each tar checked against the publisher's .md5 file
      md5_files: true
      strip: 1
      files:
        room1: {path: dataset-room1_512_16.tar, size: 1707110400, md5: '51d2b8d93ee4ada47ec0b2d10115dcf8'}
        room2: dataset-room2_512_16.tar
        room3: dataset-room3_512_16.tar
        room4: dataset-room4_512_16.tar
        room5: dataset-room5_512_16.tar
        room6: dataset-room6_512_16.tar

  penncosyvio:
    loader: penncosyvio
    summary: PennCOSYVIO, hand-held rig walking indoors and outdoors at UPenn (VI-sensor camera and IMU)
    source: https://daniilidis-group.github.io/penncosyvio/ (visensor.tar, 10.5 GB, all sequences; ground truth in the GitHub repository's data/ground_truth)
    rates: {camera: 20, imu: 200, groundtruth: 30}
    sequences: {af: af, as: as, bf: bf, bs: bs}
    splits:
      apr:
        fast: {train: [af], test: [bf]}
        slow: {train: [as], test: [bs]}
      rpr:
        fast: {train: [af], test: [bf]}
        slow: {train: [as], test: [bs]}
    validation: {fraction: 0.1}

    # `vibench data fetch penncosyvio`: the VI sensor's data for all four sequences is one tar
    # (tools/download.bash of daniilidis-group/penncosyvio: .../tarfiles/visensor.tar, "VI Sensor
    # (10.5GB)" on the project's download page; no checksum published: its sha256 is recorded at the
    # first fetch), unpacked per sequence from its visensor/<seq>/ folder; the layout inside that
    # folder is the one this reader expects (see vibench/data/penncosyvio.py), which the project
    # does not document. The ground truth comes from the repository at commit b178edf (sizes and
    # sha256 computed from that commit's files).
    download:
      base: http://visiondata.cis.upenn.edu/penncosyvio/tarfiles/
      about: >-
        the VI-sensor tar (10.5 GB, all four sequences; no published checksum) and the ground truth
        from the project's repository (sha256 pinned to commit b178edf)
      bundles:
        visensor.tar: {path: visensor.tar}
      files:
        af:
          - {path: visensor/af, in: visensor.tar, into: visensor/af}
          - url: https://raw.githubusercontent.com/daniilidis-group/penncosyvio/b178edf7b103bbec6dfb34b494df8bdff7681eeb/data/ground_truth/af/pose.txt
            into: ground_truth/af
            size: 539495
            sha256: 'ffff4edec2d21ec3a74355d1df4216c0e1bae0197a20c7fee1a02d6eac1dfc2f'
        as:
          - {path: visensor/as, in: visensor.tar, into: visensor/as}
          - url: https://raw.githubusercontent.com/daniilidis-group/penncosyvio/b178edf7b103bbec6dfb34b494df8bdff7681eeb/data/ground_truth/as/pose.txt
            into: ground_truth/as
            size: 870859
            sha256: 'bf1535a6376da72f7f5577c97065598bd548c44a60966599ef0bc5544209bb95'
        bf:
          - {path: visensor/bf, in: visensor.tar, into: visensor/bf}
          - url: https://raw.githubusercontent.com/daniilidis-group/penncosyvio/b178edf7b103bbec6dfb34b494df8bdff7681eeb/data/ground_truth/bf/pose.txt
            into: ground_truth/bf
            size: 568293
            sha256: 'b2f39e8d99b8b70a1c8ab5bedc1486abd86fd2afdadf4e9256a59048efb0df21'
        bs:
          - {path: visensor/bs, in: visensor.tar, into: visensor/bs}
          - url: https://raw.githubusercontent.com/daniilidis-group/penncosyvio/b178edf7b103bbec6dfb34b494df8bdff7681eeb/data/ground_truth/bs/pose.txt
            into: ground_truth/bs
            size: 935748
            sha256: 'd243f95b22dffbb1891b2152a477dd60175ea15b43d7c33d41dca3fadcb75f73'

  industryvi:
    loader: industryvi
    summary: IndustryVI, hand-held Orbbec RGB camera + IMU in a 1,320 m2 industrial hall, two persons
    source: https://gitlab.cc-asp.fraunhofer.de/ottf/industry_datasets (convert to the EuRoC-ASL layout vibench reads, see README)
    rates: {camera: 23, imu: 140, groundtruth: 140}
    sequences: {train1: train1, train2: train2, test1: test1, test2: test2}
    splits:
      apr:
        train1-test1: {train: [train1], test: [test1]}
        train1-test2: {train: [train1], test: [test2]}
        train2-test1: {train: [train2], test: [test1]}
        train2-test2: {train: [train2], test: [test2]}
      rpr:
        train1-test1: {train: [train1], test: [test1]}
        train1-test2: {train: [train1], test: [test2]}
        train2-test1: {train: [train2], test: [test1]}
        train2-test2: {train: [train2], test: [test2]}
    validation: {fraction: 0.1}

  synthetic:
    loader: synthetic
    summary: rendered textured hall with a simulated camera and ADIS16448-like IMU; generated on first use
    source: generated by `vibench data synth` (no download)
    rates: {camera: 20, imu: 200, groundtruth: 200}
    sequences: {train_0: train_0, train_1: train_1, train_2: train_2, train_3: train_3, test_0: test_0, test_1: test_1}
    splits:
      apr:
        default: {train: [train_0, train_1, train_2, train_3], test: [test_0, test_1]}
      rpr:
        default: {train: [train_0, train_1, train_2, train_3], test: [test_0, test_1]}
    cross_validation:  # the synthetic counterpart of the paper's cross-validated ATE table
      rpr: [swap default]
    validation: {fraction: 0.1}
    recipe: {}   # SynthRecipe fields; empty means vibench's default recipe

  # EuRoC's size without the download, for measuring vibench at the size its users run
  # (benchmarks/bench_scale.py): 752x480 grey frames at 20 Hz and an ADIS16448-like IMU at 200 Hz,
  # driven along EuRoC V1_02's ground truth (back and forth where a sequence is longer than its
  # 83 s), eleven sequences named and about as long as EuRoC's (27,040 frames in all), EuRoC's
  # splits. The trajectory is read from where `vibench data fetch euroc -s V1_02` puts it; any
  # EuRoC ground-truth file will do (a datasets.yaml of your own giving this entry another
  # `recipe.trajectory`). `vibench data synth synthetic-euroc` generates it: about 3.6 GB, tens of
  # minutes on 2 cores, with a progress bar.
  synthetic-euroc:
    loader: synthetic
    summary: EuRoC-sized synthetic workload (752x480 at 20 Hz, 200 Hz IMU, 11 sequences along V1_02's ground truth)
    source: generated by `vibench data synth synthetic-euroc` from EuRoC V1_02's ground truth (no download)
    rates: {camera: 20, imu: 200, groundtruth: 200}
    sequences:
      MH_01: MH_01
      MH_02: MH_02
      MH_03: MH_03
      MH_04: MH_04
      MH_05: MH_05
      V1_01: V1_01
      V1_02: V1_02
      V1_03: V1_03
      V2_01: V2_01
      V2_02: V2_02
      V2_03: V2_03
    splits:
      apr:
        default: {train: [MH_01, MH_03, MH_05], test: [MH_02, MH_04]}
        short: {train: [MH_01, MH_03, MH_05], test: [MH_04]}  # experiments/scale.yaml
      rpr:
        default:
          train: [MH_01, MH_03, MH_05, V1_02, V2_01, V2_03]
          test: [MH_02, MH_04, V1_01, V1_03, V2_02]
        machine-hall: {train: [MH_01, MH_03, MH_05], test: [MH_02, MH_04]}
        short: {train: [MH_01, MH_03, MH_05], test: [MH_04]}
    cross_validation:
      rpr: [swap default, leave-one-out]
    validation: {fraction: 0.1}
    recipe:
      trajectory: ${VIBENCH_DATA}/euroc/V1_02_medium/mav0/state_groundtruth_estimate0/data.csv
      back_and_forth: true
      width: 752
      height: 480
      hfov_deg: 79   # EuRoC cam0: fx 458 px at 752 px wide
      sequences:     # seconds of EuRoC's camera streams; start_s spreads them along the clock
        MH_01: {seed: 1, duration_s: 184, start_s: 0}
        MH_02: {seed: 2, duration_s: 152, start_s: 23}
        MH_03: {seed: 3, duration_s: 135, start_s: 41}
        MH_04: {seed: 4, duration_s: 101.5, start_s: 67}
        MH_05: {seed: 5, duration_s: 113.5, start_s: 89}
        V1_01: {seed: 6, duration_s: 145.5, start_s: 107}
        V1_02: {seed: 7, duration_s: 85.5, start_s: 0}
        V1_03: {seed: 8, duration_s: 107.5, start_s: 131}
        V2_01: {seed: 9, duration_s: 114, start_s: 53}
        V2_02: {seed: 10, duration_s: 117.5, start_s: 149}
        V2_03: {seed: 11, duration_s: 96, start_s: 11}
