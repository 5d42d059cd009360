#include <stdio.h>
#include <string.h>
#include <xmmintrin.h>
#include <stdint.h>
int main(){ uint64_t hr=1469598103934665603ull, hc=hr, hs=hr; int n=0;
 for(int i=0;i<100000;i++){ float x[4]; for(int k=0;k<4;k++) x[k]=0.001f+ (i*4+k)*0.0137f;
  __m128 v=_mm_loadu_ps(x); float r[4],c[4],s[4]; _mm_storeu_ps(r,_mm_rsqrt_ps(v)); _mm_storeu_ps(c,_mm_rcp_ps(v)); _mm_storeu_ps(s,_mm_sqrt_ps(v));
  for(int k=0;k<4;k++){uint32_t a,b,d; memcpy(&a,r+k,4); memcpy(&b,c+k,4); memcpy(&d,s+k,4); hr=(hr^a)*1099511628211ull; hc=(hc^b)*1099511628211ull; hs=(hs^d)*1099511628211ull;}
  if(i==1){printf("rsqrtps(%.6g)=%.9g  rcpps=%.9g\n",x[0],r[0],c[0]);}
 }
 printf("hash rsqrtps %016llx rcpps %016llx sqrtps %016llx\n",(unsigned long long)hr,(unsigned long long)hc,(unsigned long long)hs);}
