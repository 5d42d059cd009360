# name -> env assignments
declare -A S=(
 [s1_none]=""
 [s2_cbwr]="MKL_CBWR=COMPATIBLE"
 [s3_aten]="ATEN_CPU_CAPABILITY=default"
 [s4_both]="MKL_CBWR=COMPATIBLE ATEN_CPU_CAPABILITY=default"
)
S[s5_avx2cnr]="MKL_CBWR=AVX2 ATEN_CPU_CAPABILITY=default"
S[s6_avx2cnr_glibc]="MKL_CBWR=AVX2 ATEN_CPU_CAPABILITY=default GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA"
S[s7_avx2cnr_atenavx2]="MKL_CBWR=AVX2 ATEN_CPU_CAPABILITY=avx2"
S[s8_both_glibc]="MKL_CBWR=COMPATIBLE ATEN_CPU_CAPABILITY=default GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA"
S[s9_avx2cnr_atenavx2_glibc]="MKL_CBWR=AVX2 ATEN_CPU_CAPABILITY=avx2 GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA"
S[s10_mklei_avx2]="MKL_ENABLE_INSTRUCTIONS=AVX2 ATEN_CPU_CAPABILITY=avx2"
