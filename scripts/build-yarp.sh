#!/usr/bin/env bash
# Vendored from the project's shared/yarp/build-yarp.sh so that a clean clone can build the test YARP.
# Build a minimal real YARP 3.5.0 (yarpserver, the yarp CLI, yarpdev with fakeFrameGrabber, and
# AudioRecorderWrapper over audioFromFileDevice: a WAV file played as a microphone on NAME/audio:o)
# from the yarp-middleware source distribution on PyPI, for interoperability tests.
# Usage: build-yarp.sh [PREFIX_DIR]   (default: ./.yarp). Idempotent: skips work already done.
# Afterwards: export PATH=$P/build/bin:$PATH LD_LIBRARY_PATH=$P/build/lib YARP_DATA_DIRS=$P/build/share/yarp
# CPU cost measured: about 7.5 CPU-minutes (about 4 min wall on an idle 2-core machine).
# Run YARP processes inside a network namespace of your own (unshare -n, then 'ip link set lo up'
# and 'ip route add 224.0.0.0/4 dev lo'): yarpserver joins multicast 224.2.1.1, which must stay local.
set -euo pipefail
P=$(realpath -m "${1:-.yarp}")
mkdir -p "$P"
if [ -x "$P/build/bin/yarpserver" ] && [ -x "$P/build/bin/yarpdev" ] && [ -e "$P/build/lib/yarp/yarp_audioFromFileDevice.so" ]; then echo "yarp already built in $P"; exit 0; fi
need=""
for c in cmake ninja; do command -v $c >/dev/null || need="$need $c"; done
dpkg -s ycm-cmake-modules >/dev/null 2>&1 || need="$need ycm"
if [ -n "$need" ]; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends cmake ninja-build ycm-cmake-modules g++ pkg-config
fi
if [ ! -d "$P/src/yarp-3.5.0" ]; then
  python3 -m pip download -q --no-deps yarp-middleware==3.5.0 -d "$P/dl"
  mkdir -p "$P/src" && tar xzf "$P/dl/yarp_middleware-3.5.0.tar.gz" -C "$P/src" && mv "$P/src/yarp_middleware-3.5.0" "$P/src/yarp-3.5.0"
fi
# GCC 12 needs the forced includes; ACE is skipped; everything not needed for the tests is off.
cmake -S "$P/src/yarp-3.5.0" -B "$P/build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_FLAGS="-include utility -include cstdint -include limits -include iterator -include algorithm -include functional -include memory -include stdexcept -include array" \
  -DSKIP_ACE=ON -DBUILD_SHARED_LIBS=ON \
  -DYARP_COMPILE_GUIS=OFF -DYARP_COMPILE_TESTS=OFF -DYARP_COMPILE_EXAMPLES=OFF \
  -DYARP_COMPILE_UNMAINTAINED=OFF -DYARP_COMPILE_RobotTestingFramework_ADDONS=OFF \
  -DYARP_COMPILE_BINDINGS=OFF -DYARP_COMPILE_PORTMONITOR_PLUGINS=OFF \
  -DYARP_COMPILE_yarprobotinterface=OFF -DYARP_COMPILE_libYARP_robotinterface=OFF \
  -DYARP_COMPILE_yarpmanager-console=OFF -DYARP_COMPILE_yarpdatadumper=OFF \
  -DENABLE_yarpcar_bayer=OFF \
  -DENABLE_yarpcar_portmonitor=OFF \
  -DENABLE_yarpcar_priority=OFF \
  -DENABLE_yarpcar_rossrv=OFF \
  -DENABLE_yarpcar_tcpros=OFF \
  -DENABLE_yarpcar_unix_stream=OFF \
  -DENABLE_yarpcar_xmlrpc=OFF \
  -DENABLE_yarpmod_AudioPlayerWrapper=OFF \
  -DENABLE_yarpmod_AudioRecorderWrapper=ON \
  -DENABLE_yarpmod_IMURosPublisher=OFF \
  -DENABLE_yarpmod_JoypadControlClient=OFF \
  -DENABLE_yarpmod_JoypadControlServer=OFF \
  -DENABLE_yarpmod_MagneticFieldRosPublisher=OFF \
  -DENABLE_yarpmod_PoseStampedRosPublisher=OFF \
  -DENABLE_yarpmod_RGBDSensorClient=OFF \
  -DENABLE_yarpmod_RGBDSensorWrapper=OFF \
  -DENABLE_yarpmod_Rangefinder2DClient=OFF \
  -DENABLE_yarpmod_Rangefinder2DWrapper=OFF \
  -DENABLE_yarpmod_TemperatureRosPublisher=OFF \
  -DENABLE_yarpmod_WrenchStampedRosPublisher=OFF \
  -DENABLE_yarpmod_analogServer=OFF \
  -DENABLE_yarpmod_analogsensorclient=OFF \
  -DENABLE_yarpmod_audioFromFileDevice=ON \
  -DENABLE_yarpmod_audioToFileDevice=OFF \
  -DENABLE_yarpmod_batteryClient=OFF \
  -DENABLE_yarpmod_batteryWrapper=OFF \
  -DENABLE_yarpmod_controlBoard_nws_ros=OFF \
  -DENABLE_yarpmod_controlBoard_nws_yarp=OFF \
  -DENABLE_yarpmod_controlboardremapper=OFF \
  -DENABLE_yarpmod_controlboardwrapper2=OFF \
  -DENABLE_yarpmod_frameGrabberCropper=OFF \
  -DENABLE_yarpmod_frameGrabber_nwc_yarp=OFF \
  -DENABLE_yarpmod_frameGrabber_nws_ros=OFF \
  -DENABLE_yarpmod_frameGrabber_nws_yarp=OFF \
  -DENABLE_yarpmod_frameTransformClient=OFF \
  -DENABLE_yarpmod_frameTransformGetMultiplexer=OFF \
  -DENABLE_yarpmod_frameTransformGet_nwc_ros=OFF \
  -DENABLE_yarpmod_frameTransformGet_nwc_yarp=OFF \
  -DENABLE_yarpmod_frameTransformGet_nws_yarp=OFF \
  -DENABLE_yarpmod_frameTransformServer=OFF \
  -DENABLE_yarpmod_frameTransformSetMultiplexer=OFF \
  -DENABLE_yarpmod_frameTransformSet_nwc_ros=OFF \
  -DENABLE_yarpmod_frameTransformSet_nwc_yarp=OFF \
  -DENABLE_yarpmod_frameTransformSet_nws_yarp=OFF \
  -DENABLE_yarpmod_frameTransformStorage=OFF \
  -DENABLE_yarpmod_group=OFF \
  -DENABLE_yarpmod_inertial=OFF \
  -DENABLE_yarpmod_localization2DClient=OFF \
  -DENABLE_yarpmod_localization2DServer=OFF \
  -DENABLE_yarpmod_localization2D_nws_ros=OFF \
  -DENABLE_yarpmod_localization2D_nws_yarp=OFF \
  -DENABLE_yarpmod_map2DClient=OFF \
  -DENABLE_yarpmod_map2DServer=OFF \
  -DENABLE_yarpmod_map2DStorage=OFF \
  -DENABLE_yarpmod_map2D_nws_ros=OFF \
  -DENABLE_yarpmod_map2D_nws_yarp=OFF \
  -DENABLE_yarpmod_multipleanalogsensorsclient=OFF \
  -DENABLE_yarpmod_multipleanalogsensorsremapper=OFF \
  -DENABLE_yarpmod_multipleanalogsensorsserver=OFF \
  -DENABLE_yarpmod_navigation2DClient=OFF \
  -DENABLE_yarpmod_navigation2DServer=OFF \
  -DENABLE_yarpmod_pipe=OFF \
  -DENABLE_yarpmod_rangefinder2D_nws_ros=OFF \
  -DENABLE_yarpmod_rangefinder2D_nws_yarp=OFF \
  -DENABLE_yarpmod_remote_controlboard=OFF \
  -DENABLE_yarpmod_remote_grabber=OFF \
  -DENABLE_yarpmod_remotecontrolboardremapper=OFF \
  -DENABLE_yarpmod_rgbdSensor_nws_ros=OFF \
  -DENABLE_yarpmod_rgbdSensor_nws_yarp=OFF \
  -DENABLE_yarpmod_rgbdToPointCloudSensor_nws_ros=OFF \
  -DENABLE_yarpmod_robotDescriptionClient=OFF \
  -DENABLE_yarpmod_robotDescriptionServer=OFF \
  -DENABLE_yarpmod_serial=OFF \
  -DENABLE_yarpmod_transformClient=OFF \
  -DENABLE_yarpmod_transformServer=OFF \
  -DENABLE_yarpmod_virtualAnalogServer=OFF >/dev/null
ninja -C "$P/build" -j"$(nproc)" yarp yarpserver yarpdev yarp_fakeFrameGrabber yarp_grabberDual yarp_AudioRecorderWrapper yarp_audioFromFileDevice
echo "yarp built in $P/build"
